"""Optimise operator: rewrite the c_i F-curves so the simulated arm matches the keyed target
rotations (background, progress, Esc cancels; the previous curves go to '<action> backup')."""

import bpy

from ..addon import fcurves, jobs, optimise_scene, simulate_scene
from ..errors import SynergistError
from ..sim.description import DOFS


class SYNERGIST_OT_optimise(jobs.JobOperator, bpy.types.Operator):
    """Optimise the synergy coefficients c_i to match the keyed rotations of the arm bones"""

    bl_idname = "synergist.optimise"
    bl_label = "Optimise Coefficients"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Optimise"

    def prepare(self, context):
        self._inputs = inp = optimise_scene.gather(context.scene)
        return lambda progress, cancelled: optimise_scene.compute(inp, progress=progress, cancelled=cancelled)

    def apply(self, context, result):
        if result is None or result.cancelled:
            return {"CANCELLED"}
        backup = optimise_scene.apply(context.scene, self._inputs, result, undo=False)  # the UNDO flag pushes
        self.report({"INFO"}, "Optimised in {:.1f} s (previous curves in {}); r² {}".format(
            result.seconds, backup.name,
            ", ".join(f"{d} {result.r2_before[d]:.3f} -> {result.r2_after[d]:.3f}"
                      for d in DOFS if d in result.r2_after)))
        return {"FINISHED"}


class SYNERGIST_OT_restore_backup(bpy.types.Operator):
    """Copy the c_i curves of '<action> backup' back into the controls' active Action"""

    bl_idname = "synergist.restore_backup"
    bl_label = "Restore Previous Curves"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        try:
            obj = simulate_scene.find_controls(context.scene)
            backup = optimise_scene.restore_backup(obj)
            simulate_scene.simulate_scene(context.scene)
        except SynergistError as exc:
            self.report({"ERROR"}, jobs.error_line(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Restored the curves of {backup.name} into {fcurves.active_action(obj).name}")
        return {"FINISHED"}


CLASSES = (SYNERGIST_OT_optimise, SYNERGIST_OT_restore_backup)
