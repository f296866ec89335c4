"""Run the EMG chain and NMF on the included recordings and build the synergy curves."""

import bpy

from ..addon import extract_scene
from ..addon.jobs import JobOperator


class SYNERGIST_OT_extract(JobOperator, bpy.types.Operator):
    """Process the EMG, extract synergies (NMF) and key them on the character's controls object"""

    bl_idname = "synergist.extract"
    bl_label = "Extract Synergies"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Extract synergies"

    def prepare(self, context):
        spec = extract_scene.build_spec(context)  # reads bpy here, on the main thread
        return lambda progress, cancelled: extract_scene.compute(spec, progress, cancelled)

    def apply(self, context, result):
        if result is None:
            return {"CANCELLED"}
        obj = extract_scene.apply(context, result)
        self.report({"INFO"}, f"{obj.name}: {result['n']} synergies, {len(result['trials'])} trial Actions")
        return {"FINISHED"}


CLASSES = (SYNERGIST_OT_extract,)
