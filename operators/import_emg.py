"""Import EMG recordings (C3D analog channels or CSV) into the recordings and channel lists."""

import bpy
from bpy.props import StringProperty

from ..addon import jobs
from ..addon.props import settings
from ..addon.scene import recordings
from . import common


class SYNERGIST_OT_import_emg(common.ImportOperator, jobs.JobOperator, bpy.types.Operator):
    """Add EMG recordings (C3D or CSV, several at once) and list their channels"""

    bl_idname = "synergist.import_emg"
    bl_label = "Add EMG Recordings"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Add EMG recordings"

    filter_glob: StringProperty(default="*.c3d;*.csv;*.tsv;*.txt", options={"HIDDEN"})
    condition: StringProperty(name="Condition", default="",
                              description="Condition for files whose name holds none (e.g. 4m)")
    subject: StringProperty(name="Subject", default="S01")

    @staticmethod
    def compute(paths, progress):
        return recordings.load_files(paths, progress)

    def apply(self, context, paths, loaded):
        n = recordings.add_recordings(context, paths, self.condition, self.subject, loaded)
        self.report({"INFO"}, f"Added {n} recording(s); {len(settings(context).extract.channels)} channels listed")


class SYNERGIST_OT_recording_remove(jobs.Operator, bpy.types.Operator):
    """Remove the selected recording from the list"""

    bl_idname = "synergist.recording_remove"
    bl_label = "Remove Recording"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return common.has_recordings(cls, context)

    def run(self, context):
        s = settings(context).extract
        s.recordings.remove(min(s.recording_index, len(s.recordings) - 1))
        s.recording_index = max(0, min(s.recording_index, len(s.recordings) - 1))


class SYNERGIST_OT_recordings_clear(jobs.Operator, bpy.types.Operator):
    """Clear the recordings and channel lists"""

    bl_idname = "synergist.recordings_clear"
    bl_label = "Clear Recordings"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        s = settings(context).extract if context.scene is not None else None
        return s is not None and (len(s.recordings) > 0 or len(s.channels) > 0) or \
            common.refuse(cls, "The lists are empty")

    def run(self, context):
        recordings.clear(context)


class SYNERGIST_OT_channels_toggle(jobs.Operator, bpy.types.Operator):
    """Include all channels that name a known muscle, or none"""

    bl_idname = "synergist.channels_toggle"
    bl_label = "Toggle Channels"
    bl_options = {"REGISTER", "UNDO"}

    include: bpy.props.BoolProperty(name="Include", default=True)

    @classmethod
    def poll(cls, context):
        return (context.scene is not None and len(settings(context).extract.channels) > 0) or \
            common.refuse(cls, "No channels listed (Add EMG Recordings first)")

    def run(self, context):
        recordings.toggle_channels(context, self.include)


CLASSES = (SYNERGIST_OT_import_emg, SYNERGIST_OT_recording_remove, SYNERGIST_OT_recordings_clear,
           SYNERGIST_OT_channels_toggle)
