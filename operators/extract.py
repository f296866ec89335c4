"""Run the EMG chain and NMF on the included recordings and build the synergy curves."""

import bpy

from ..addon import jobs
from ..addon.scene import extract
from . import common


class SYNERGIST_OT_extract(jobs.JobOperator, bpy.types.Operator):
    """Process the EMG, extract synergies (NMF) and key them on the character's controls object"""

    bl_idname = "synergist.extract"
    bl_label = "Extract Synergies"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Extract synergies"

    @classmethod
    def can_run(cls, context):
        return common.object_mode(cls, context) and common.has_recordings(cls, context)

    def gather(self, context):
        return extract.build_spec(context)

    compute = staticmethod(extract.compute)

    def apply(self, context, spec, result):
        obj = extract.apply(context, result)
        self.report({"INFO"}, f"{obj.name}: {result['n']} synergies, {len(result['trials'])} trial Actions")


CLASSES = (SYNERGIST_OT_extract,)
