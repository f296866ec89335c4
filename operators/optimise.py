"""Optimise operator: rewrite the c_i F-curves so the simulated arm matches the keyed target
rotations (background, progress, Esc cancels; the previous curves are kept in a backup Action)."""

import bpy

from ..addon import jobs
from ..addon.scene import optimise
from ..sim.thesis.description import DOFS
from . import common


class SYNERGIST_OT_optimise(jobs.JobOperator, bpy.types.Operator):
    """Optimise the synergy coefficients c_i to match the keyed rotations of the arm bones"""

    bl_idname = "synergist.optimise"
    bl_label = "Optimise Coefficients"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Optimise"

    @classmethod
    def can_run(cls, context):
        return common.has_rig(cls, context) and common.has_controls(cls, context)

    def gather(self, context):
        return optimise.gather(context.scene, warm=True)  # after a small edit, from the last solve

    compute = staticmethod(optimise.compute)

    def apply(self, context, inputs, result):
        backup = optimise.apply(context.scene, inputs, result, undo=False)  # the UNDO flag pushes
        self.report({"INFO"}, "Optimised in {:.1f} s{} (previous curves in {}); r² {}".format(
            result.seconds, " (warm start from the last optimisation)" if getattr(result, "start", "") == "warm" else "",
            backup.name,
            ", ".join(f"{d} {result.r2_before[d]:.3f} -> {result.r2_after[d]:.3f}"
                      for d in (DOFS if DOFS[0] in result.r2_after else result.r2_after))) +
            (f"; re-keyed: {inputs.note}" if getattr(inputs, "note", "") else "") +
            "".join(f"; {n}" for n in getattr(result, "notes", [])))


# Restore (synergist.restore_backup) lives in operators/backups.py.
CLASSES = (SYNERGIST_OT_optimise,)
