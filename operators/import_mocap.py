"""Import mocap: BVH / FBX (Blender's importers) or C3D markers (as empties), several files at once."""

import os

import bpy
from bpy.props import BoolProperty, CollectionProperty, EnumProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from ..addon import mocap_import
from ..addon.jobs import JobOperator, error_line
from ..errors import SynergistError


def load_markers(paths, progress=lambda f, m="": None):
    """dict path -> read_markers(path) for the C3D files among ``paths`` (no bpy)."""
    out = {}
    c3d = [p for p in paths if os.path.splitext(p)[1].lower() == ".c3d"]
    for k, path in enumerate(c3d):
        progress(k / max(1, len(c3d)), os.path.basename(path))
        if not os.path.isfile(path):
            raise SynergistError(f"{path}: no such C3D file")
        out[path] = mocap_import.read_markers(path)
    return out


def import_files(context, paths, rate_mode="ADAPT", drive_arm=False, armature=None,
                 bvh_axes=("-Z", "Y"), loaded=None):
    """Import each file by its extension; returns a list of (path, what was made).

    ``bvh_axes``: (forward, up) of BVH files (("-Z", "Y") for the usual Y-up BVH; ("Y", "Z")
    for files from Blender's own exporter). ``loaded``: :func:`load_markers` of the paths.
    """
    made = []
    loaded = loaded or {}
    for path in paths:
        ext = os.path.splitext(path)[1].lower()
        if ext == ".bvh":
            rig = mocap_import.import_bvh(context, path, rate_mode, axis_forward=bvh_axes[0],
                                          axis_up=bvh_axes[1])
            made.append((path, rig.name))
        elif ext == ".fbx":
            rigs = mocap_import.import_fbx(context, path, rate_mode)
            made.append((path, ", ".join(r.name for r in rigs)))
        elif ext == ".c3d":
            coll = mocap_import.import_c3d_markers(context, path, rate_mode,
                                                    trial=mocap_import.trial_name(path),
                                                    data=loaded.get(path))
            made.append((path, coll.name))
            for rec in context.scene.synergist.recordings:
                if os.path.abspath(rec.filepath) == os.path.abspath(path):
                    rec.markers = coll.name
            if drive_arm:
                rig, action = mocap_import.drive_arm_from_markers(context, coll, armature)
                made.append((path, f"{rig.name} / {action.name}"))
        else:
            raise SynergistError(f"{path}: unknown mocap type {ext!r} (expected .bvh, .fbx or .c3d)")
    return made


class SYNERGIST_OT_import_mocap(JobOperator, bpy.types.Operator, ImportHelper):
    """Import motion capture: BVH or FBX onto an armature, or C3D markers as animated empties"""

    bl_idname = "synergist.import_mocap"
    bl_label = "Import Mocap"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Import mocap"
    modal_from_execute = True  # C3D files are read in a worker thread (Esc cancels)

    filter_glob: StringProperty(default="*.bvh;*.fbx;*.c3d", options={"HIDDEN"})
    files: CollectionProperty(type=bpy.types.OperatorFileListElement, options={"HIDDEN", "SKIP_SAVE"})
    directory: StringProperty(subtype="DIR_PATH", options={"HIDDEN", "SKIP_SAVE"})
    rate_mode: EnumProperty(name="Frame rate", default="ADAPT",
                            items=[("ADAPT", "Adapt scene", "Set the scene rate to the mocap rate"),
                                   ("RESAMPLE", "Resample", "Resample onto the scene's frame rate")])
    drive_arm: BoolProperty(name="Drive arm from markers", default=False,
                            description="C3D: bake the arm bones' rotations from the markers")
    bvh_z_up: BoolProperty(name="BVH is Z up", default=False,
                           description="BVH written in Blender's Z-up space (Blender's own exporter); "
                                       "off for the usual Y-up BVH files")

    def invoke(self, context, event):
        s = context.scene.synergist
        self.rate_mode, self.drive_arm = s.rate_mode, s.drive_arm
        return ImportHelper.invoke(self, context, event)

    def _paths(self):
        return [os.path.join(self.directory, f.name) for f in self.files if f.name] or [self.filepath]

    def prepare(self, context):
        paths = self._paths()
        return lambda progress, cancelled: load_markers(paths, progress)

    def apply(self, context, loaded):
        paths = self._paths()
        made = import_files(context, paths, self.rate_mode, self.drive_arm,
                            context.scene.synergist.armature,
                            ("Y", "Z") if self.bvh_z_up else ("-Z", "Y"), loaded)
        self.report({"INFO"}, f"Imported {len(paths)} file(s): " + "; ".join(m for _, m in made)[:200])
        return {"FINISHED"}


class SYNERGIST_OT_drive_arm(bpy.types.Operator):
    """Bake the armature's arm bones from the active recording's marker empties"""

    bl_idname = "synergist.drive_arm"
    bl_label = "Drive Arm from Markers"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        s = context.scene.synergist
        if not s.recordings:
            self.report({"ERROR"}, "Drive arm: no recording selected")
            return {"CANCELLED"}
        rec = s.recordings[min(s.recording_index, len(s.recordings) - 1)]
        coll = bpy.data.collections.get(rec.markers)
        if coll is None:
            self.report({"ERROR"}, f"{rec.filepath}: its markers are not imported (Import Mocap first)")
            return {"CANCELLED"}
        try:
            rig, action = mocap_import.drive_arm_from_markers(context, coll, s.armature)
        except SynergistError as exc:
            self.report({"ERROR"}, error_line(exc))
            return {"CANCELLED"}
        s.armature = rig
        self.report({"INFO"}, f"Baked {action.name} on {rig.name}")
        return {"FINISHED"}


CLASSES = (SYNERGIST_OT_import_mocap, SYNERGIST_OT_drive_arm)
