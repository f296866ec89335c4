"""What the operators share: poll conditions, the import-operator invoke (file browser, or the
dropped files), and the FileHandlers that import files dropped on the 3D View (Blender 4.1+).

Base classes: short operators derive from ``(jobs.Operator, bpy.types.Operator)`` and
implement ``run(context)``; long ones from ``(jobs.JobOperator, bpy.types.Operator)``; import
operators from ``(ImportOperator, jobs.JobOperator, bpy.types.Operator)``: ImportOperator
(with ImportHelper) comes first so that its ``invoke`` opens the file browser.
"""

import os

import bpy
from bpy.props import CollectionProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from ..addon.props import settings


def refuse(cls, message):
    """A failed poll with its reason (shown in the button's tooltip)."""
    cls.poll_message_set(message)
    return False


def object_mode(cls, context):
    return context.mode == "OBJECT" or refuse(cls, "Switch to Object Mode first")


def has_rig(cls, context):
    """The scene has the character's armature (picked, or the only one)."""
    if context.scene is None:
        return False
    if settings(context).extract.armature is not None:
        return True
    return any(o.type == "ARMATURE" for o in context.scene.objects) or \
        refuse(cls, "The scene has no armature (import mocap or pick the armature)")


def has_controls(cls, context):
    """The scene has a controls object (after an extraction)."""
    if context.scene is None:
        return False
    if settings(context).extract.controls is not None:
        return True
    return any(o.synergist.is_controls for o in context.scene.objects) or \
        refuse(cls, "No controls object yet (extract synergies first)")


def has_recordings(cls, context):
    return (context.scene is not None and len(settings(context).extract.recordings) > 0) or \
        refuse(cls, "No recordings (Add EMG Recordings first)")


class ImportOperator(ImportHelper):
    """File-browser import, several files at once, or the files dropped on the 3D View; the
    job's gather step is the list of paths (subclasses give ``compute`` and ``apply``)."""

    files: CollectionProperty(type=bpy.types.OperatorFileListElement, options={"HIDDEN", "SKIP_SAVE"})
    directory: StringProperty(subtype="DIR_PATH", options={"HIDDEN", "SKIP_SAVE"})
    modal_from_execute = True  # after the browser: read the files in a worker thread (Esc cancels)

    def invoke(self, context, event):
        self.defaults_from_scene(context)
        if self.properties.is_property_set("filepath") or (self.directory and len(self.files)):
            # Dropped files (a FileHandler): a dialog for the options, then execute.
            if hasattr(ImportHelper, "invoke_popup"):
                return self.invoke_popup(context)
            return self.execute(context)
        return ImportHelper.invoke(self, context, event)

    @classmethod
    def can_run(cls, context):
        return object_mode(cls, context)

    def defaults_from_scene(self, context):
        """Pre-fill the options from the scene's settings (subclasses)."""

    def paths(self):
        return [os.path.join(self.directory, f.name) for f in self.files if f.name] or [self.filepath]

    def gather(self, context):
        """The job's inputs: the chosen (or dropped) file paths."""
        return self.paths()


def _file_handlers():
    """The 3D View drop targets: mocap (.bvh, .fbx, .c3d markers) and EMG (.c3d analogs, .csv);
    a .c3d dropped offers both."""
    if not hasattr(bpy.types, "FileHandler"):  # Blender < 4.1
        return ()

    def drop_in_3d_view(cls, context):
        return context.area is not None and context.area.type == "VIEW_3D"

    def handler(name, label, operator, extensions):
        return type(name, (bpy.types.FileHandler,), {
            "bl_idname": name, "bl_label": label, "bl_import_operator": operator,
            "bl_file_extensions": extensions, "poll_drop": classmethod(drop_in_3d_view)})

    return (handler("SYNERGIST_FH_mocap", "Synergist: mocap", "synergist.import_mocap", ".bvh;.fbx;.c3d"),
            handler("SYNERGIST_FH_emg", "Synergist: EMG recordings", "synergist.import_emg", ".c3d;.csv"))


CLASSES = _file_handlers()
