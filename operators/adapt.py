"""Adapt operator: fit the muscle parameters to the target motion (thesis Eq 4.8), in the background."""

import bpy

from ..addon import jobs
from ..addon.props import settings
from ..addon.scene import adapt
from ..sim.thesis.description import DOFS
from . import common


class SYNERGIST_OT_adapt(jobs.JobOperator, bpy.types.Operator):
    """Adapt F0, l_mr, r and q_r of each DoF's muscles so the synergies reproduce the target motion"""

    bl_idname = "synergist.adapt"
    bl_label = "Adapt Muscles"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Adapt"

    @classmethod
    def can_run(cls, context):
        return common.has_rig(cls, context) and common.has_controls(cls, context)

    def gather(self, context):
        return adapt.gather(context.scene)

    compute = staticmethod(adapt.compute)

    def apply(self, context, inputs, result):
        adapt.apply(context.scene, inputs, result)
        dofs = DOFS if DOFS[0] in result.r2_after else tuple(result.r2_after)  # the thesis arm's 3 or MyoArm's 7
        self.report({"INFO"}, "Adapted in {:.1f} s; r² {}".format(
            result.seconds, ", ".join(f"{d} {result.r2_before[d]:.3f} -> {result.r2_after[d]:.3f}" for d in dofs)))


class SYNERGIST_OT_adapt_reset(jobs.Operator, bpy.types.Operator):
    """Forget the adapted muscle parameters (use the model built from the rig)"""

    bl_idname = "synergist.adapt_reset"
    bl_label = "Reset Muscles"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        s = settings(context).sim if context.scene is not None else None
        return (s is not None and bool(s.adapted_desc or s.myoarm_scalings)) or \
            common.refuse(cls, "The muscles are not adapted")

    def run(self, context):
        adapt.reset(context.scene)


CLASSES = (SYNERGIST_OT_adapt, SYNERGIST_OT_adapt_reset)
