"""Throw to Target (issue 13): re-optimise the c_i keys for a target point or a release speed,
re-simulate and bake the arm and the ball's flight (background, Esc cancels; the previous
curves are kept in a backup Action)."""

import bpy

from ..addon import jobs
from ..addon.scene import throw
from ..addon.props import settings
from . import common


class SYNERGIST_OT_throw_to_target(jobs.JobOperator, bpy.types.Operator):
    """Re-optimise the synergy coefficients so the ball lands on the target Empty (or leaves the hand at the
    goal speed), then re-simulate and bake the arm and the ball"""

    bl_idname = "synergist.throw_to_target"
    bl_label = "Throw to Target"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Throw to Target"

    @classmethod
    def can_run(cls, context):
        if not (common.object_mode(cls, context) and common.has_rig(cls, context)
                and common.has_controls(cls, context)):
            return False
        s = settings(context).sim
        if s.throw_goal == "TARGET" and s.throw_target is None:
            return common.refuse(cls, "Pick the target Empty first")
        return True

    def gather(self, context):
        return throw.gather(context.scene)

    compute = staticmethod(throw.compute)

    def apply(self, context, inputs, result):
        report = throw.apply(context.scene, inputs, result)
        self.report({"INFO"}, "Thrown in {:.1f} s (previous curves in {}); {}".format(
            result.seconds, report["backup"], "; ".join(throw.report_lines(report)[:3])))


CLASSES = (SYNERGIST_OT_throw_to_target,)
