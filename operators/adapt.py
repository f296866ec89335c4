"""Adapt operator: fit the muscle parameters to the target motion (thesis Eq 4.8), in the background."""

import bpy

from ..addon import adapt_scene, jobs
from ..sim.description import DOFS


class SYNERGIST_OT_adapt(jobs.JobOperator, bpy.types.Operator):
    """Adapt F0, l_mr, r and q_r of each DoF's muscles so the synergies reproduce the target motion"""

    bl_idname = "synergist.adapt"
    bl_label = "Adapt Muscles"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Adapt"

    def prepare(self, context):
        self._inputs = inp = adapt_scene.gather(context.scene)
        return lambda progress, cancelled: adapt_scene.compute(inp, progress=progress, cancelled=cancelled)

    def apply(self, context, result):
        if result is None:
            return {"CANCELLED"}
        adapt_scene.apply(context.scene, self._inputs, result)
        self.report({"INFO"}, "Adapted in {:.1f} s; r² {}".format(
            result.seconds, ", ".join(f"{d} {result.r2_before[d]:.3f} -> {result.r2_after[d]:.3f}" for d in DOFS)))
        return {"FINISHED"}


class SYNERGIST_OT_adapt_reset(bpy.types.Operator):
    """Forget the adapted muscle parameters (use the model built from the rig)"""

    bl_idname = "synergist.adapt_reset"
    bl_label = "Reset Muscles"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        adapt_scene.reset(context.scene)
        return {"FINISHED"}


CLASSES = (SYNERGIST_OT_adapt, SYNERGIST_OT_adapt_reset)
