"""Import mocap: BVH / FBX (Blender's importers) or C3D markers (as empties), several files at once."""

import bpy
from bpy.props import BoolProperty, EnumProperty, StringProperty

from ..addon import jobs
from ..addon.props import settings
from ..addon.scene import armature, mocap
from . import common


class SYNERGIST_OT_import_mocap(common.ImportOperator, jobs.JobOperator, bpy.types.Operator):
    """Import motion capture: BVH or FBX onto an armature, or C3D markers as animated empties"""

    bl_idname = "synergist.import_mocap"
    bl_label = "Import Mocap"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Import mocap"

    filter_glob: StringProperty(default="*.bvh;*.fbx;*.c3d", options={"HIDDEN"})
    rate_mode: EnumProperty(name="Frame rate", default="ADAPT",
                            items=[("ADAPT", "Adapt scene", "Set the scene rate to the mocap rate"),
                                   ("RESAMPLE", "Resample", "Resample onto the scene's frame rate")])
    drive_arm: BoolProperty(name="Drive arm from markers", default=False,
                            description="C3D: bake the arm bones' rotations from the markers")
    bvh_z_up: BoolProperty(name="BVH is Z up", default=False,
                           description="BVH written in Blender's Z-up space (Blender's own exporter); "
                                       "off for the usual Y-up BVH files")

    def defaults_from_scene(self, context):
        s = settings(context).extract
        self.rate_mode, self.drive_arm = s.rate_mode, s.drive_arm

    def gather(self, context):
        rig = settings(context).extract.armature
        if self.drive_arm and rig is not None:
            armature.detect_arm(rig)  # a rig without a right arm fails here, before any file is read
        return mocap.MocapInputs(self.paths(), bool(self.drive_arm))

    @staticmethod
    def compute(inputs, progress):
        return mocap.load_mocap(inputs, progress)

    def apply(self, context, inputs, loaded):
        paths = inputs.paths
        made = mocap.import_files(context, paths, self.rate_mode, self.drive_arm,
                                  settings(context).extract.armature,
                                  ("Y", "Z") if self.bvh_z_up else ("-Z", "Y"), loaded.markers, loaded.angles)
        self.report({"INFO"}, f"Imported {len(paths)} file(s): " + "; ".join(m for _, m in made)[:200])


class SYNERGIST_OT_drive_arm(jobs.JobOperator, bpy.types.Operator):
    """Bake the ISB joint angles of the active recording (relative to the chest bone, from the rig's rest pose) onto the armature's arm, in a new Action"""

    bl_idname = "synergist.drive_arm"
    bl_label = "Drive Arm from Markers"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Drive arm"

    @classmethod
    def can_run(cls, context):
        return common.object_mode(cls, context) and common.has_recordings(cls, context)

    def gather(self, context):
        s = settings(context).extract
        rec = s.recordings[min(s.recording_index, len(s.recordings) - 1)]
        coll = bpy.data.collections.get(rec.markers) if rec.markers else None
        return mocap.drive_gather(context, coll, bpy.path.abspath(rec.filepath), s.armature)

    compute = staticmethod(mocap.drive_compute)

    def apply(self, context, inputs, result):
        rig, action = mocap.drive_apply(context, inputs, result)
        settings(context).extract.armature = rig
        self.report({"INFO"}, f"Baked {action.name} on {rig.name}: {action.get('synergist_rest_pose', '')}")


CLASSES = (SYNERGIST_OT_import_mocap, SYNERGIST_OT_drive_arm)
