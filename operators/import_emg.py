"""Import EMG recordings (C3D analog channels or CSV) into the recordings and channel lists."""

import os

import bpy
from bpy.props import CollectionProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from ..addon import channel_ui
from ..addon.jobs import JobOperator


class SYNERGIST_OT_import_emg(JobOperator, bpy.types.Operator, ImportHelper):
    """Add EMG recordings (C3D or CSV, several at once) and list their channels"""

    bl_idname = "synergist.import_emg"
    bl_label = "Add EMG Recordings"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Add EMG recordings"
    modal_from_execute = True  # files are read in a worker thread (Esc cancels)

    filter_glob: StringProperty(default="*.c3d;*.csv;*.tsv;*.txt", options={"HIDDEN"})
    files: CollectionProperty(type=bpy.types.OperatorFileListElement, options={"HIDDEN", "SKIP_SAVE"})
    directory: StringProperty(subtype="DIR_PATH", options={"HIDDEN", "SKIP_SAVE"})
    condition: StringProperty(name="Condition", default="",
                              description="Condition for files whose name holds none (e.g. 4m)")
    subject: StringProperty(name="Subject", default="S01")

    def _paths(self):
        return [os.path.join(self.directory, f.name) for f in self.files if f.name] or [self.filepath]

    def prepare(self, context):
        paths = self._paths()
        return lambda progress, cancelled: channel_ui.load_files(paths, progress)

    def apply(self, context, loaded):
        n = channel_ui.add_recordings(context, self._paths(), self.condition, self.subject, loaded)
        s = context.scene.synergist
        self.report({"INFO"}, f"Added {n} recording(s); {len(s.channels)} channels listed")
        return {"FINISHED"}


class SYNERGIST_OT_recording_remove(bpy.types.Operator):
    """Remove the selected recording from the list"""

    bl_idname = "synergist.recording_remove"
    bl_label = "Remove Recording"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        s = context.scene.synergist
        if not s.recordings:
            return {"CANCELLED"}
        s.recordings.remove(s.recording_index)
        s.recording_index = max(0, min(s.recording_index, len(s.recordings) - 1))
        return {"FINISHED"}


class SYNERGIST_OT_recordings_clear(bpy.types.Operator):
    """Clear the recordings and channel lists"""

    bl_idname = "synergist.recordings_clear"
    bl_label = "Clear Recordings"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        channel_ui.clear(context)
        return {"FINISHED"}


class SYNERGIST_OT_channels_toggle(bpy.types.Operator):
    """Include all channels that name a known muscle, or none"""

    bl_idname = "synergist.channels_toggle"
    bl_label = "Toggle Channels"
    bl_options = {"REGISTER", "UNDO"}

    include: bpy.props.BoolProperty(name="Include", default=True)

    def execute(self, context):
        from ..analysis import channels

        for ch in context.scene.synergist.channels:
            ch.include = self.include and channels.muscle_for(ch.label) is not None and ch.rms_v > 0
        return {"FINISHED"}


CLASSES = (SYNERGIST_OT_import_emg, SYNERGIST_OT_recording_remove, SYNERGIST_OT_recordings_clear,
           SYNERGIST_OT_channels_toggle)
