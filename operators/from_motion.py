"""From Motion (issue 13): synergies from the active trial's joint angles alone (inverse dynamics,
static optimisation, NMF), keyed on the controls object as Extract does (background, Esc cancels)."""

import bpy

from ..addon import jobs
from ..addon.scene import from_motion
from . import common


class SYNERGIST_OT_from_motion(jobs.JobOperator, bpy.types.Operator):
    """Estimate muscle synergies from the motion alone (no EMG): inverse dynamics and static optimisation of the
    arm, then NMF; writes the c_i curves and weights as Extract does"""

    bl_idname = "synergist.from_motion"
    bl_label = "From Motion"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "From Motion"

    @classmethod
    def can_run(cls, context):
        return common.object_mode(cls, context)

    def gather(self, context):
        return from_motion.gather(context)

    compute = staticmethod(from_motion.compute)

    def apply(self, context, inputs, result):
        obj = from_motion.apply(context, inputs, result)
        self.report({"INFO"}, f"{obj.name}: {result['n']} synergies from motion; "
                              f"{from_motion.panel_line(result)} (report in Text '{from_motion.REPORT_TEXT}')")


CLASSES = (SYNERGIST_OT_from_motion,)
