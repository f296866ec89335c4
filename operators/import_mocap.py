"""Import mocap: BVH / FBX (Blender's importers) or C3D markers (as empties), several files at once."""

import bpy
from bpy.props import BoolProperty, EnumProperty, StringProperty

from ..addon import jobs
from ..addon.props.enums import IMPORT_SCALE_ITEMS, RATE_MODE_ITEMS
from ..addon.props import settings
from ..addon.scene import armature, mocap
from ..errors import SynergistError
from . import common


class SYNERGIST_OT_import_mocap(common.ImportOperator, jobs.JobOperator, bpy.types.Operator):
    """Import motion capture: BVH or FBX onto an armature, or C3D markers as animated empties"""

    bl_idname = "synergist.import_mocap"
    bl_label = "Import Mocap"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Import mocap"

    filter_glob: StringProperty(default="*.bvh;*.fbx;*.c3d", options={"HIDDEN"})
    rate_mode: EnumProperty(name="Frame rate", default="AUTO", items=RATE_MODE_ITEMS)
    import_scale: EnumProperty(name="Import scale", default="AUTO", items=IMPORT_SCALE_ITEMS)
    drive_arm: BoolProperty(name="Drive arm from markers", default=False,
                            description="C3D: bake the arm bones' rotations from the markers onto the picked "
                                        "(or active) armature")
    new_arm: BoolProperty(name="New stick arm", default=False,
                          description="Drive arm without a character: bake onto a new stick armature")
    bvh_z_up: BoolProperty(name="BVH is Z up", default=False,
                           description="BVH written in Blender's Z-up space (Blender's own exporter); "
                                       "off for the usual Y-up BVH files")

    def defaults_from_scene(self, context):
        s = settings(context).extract
        self.rate_mode, self.drive_arm, self.new_arm = s.rate_mode, s.drive_arm, s.new_arm
        self.import_scale = s.import_scale

    def gather(self, context):
        rig = mocap.drive_target(context, self.new_arm) if self.drive_arm else None
        if rig is not None:
            armature.detect_arm(rig)  # a rig without a right arm fails here, before any file is read
        return mocap.MocapInputs(self.paths(), bool(self.drive_arm))

    @staticmethod
    def compute(inputs, progress):
        return mocap.load_mocap(inputs, progress)

    def apply(self, context, inputs, loaded):
        paths, notes = inputs.paths, []
        rig = mocap.drive_target(context, self.new_arm) if self.drive_arm else None
        made = mocap.import_files(context, paths, self.rate_mode, self.drive_arm, rig,
                                  ("Y", "Z") if self.bvh_z_up else ("-Z", "Y"), loaded.markers, loaded.angles,
                                  scale=self.import_scale, notes=notes)
        self.report({"INFO"}, f"Imported {len(paths)} file(s): " + "; ".join(m for _, m in made)[:200]
                    + "".join(f". {n}" for n in notes))


class SYNERGIST_OT_drive_arm(jobs.JobOperator, bpy.types.Operator):
    """Bake the ISB joint angles of the imported C3D markers (relative to the chest bone, from the rig's rest pose) onto the picked character's arm (or the active armature), in a new Action"""

    bl_idname = "synergist.drive_arm"
    bl_label = "Drive Arm from Markers"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Drive arm"

    new_arm: BoolProperty(name="New stick arm", default=False,
                          description="Bake onto a new stick armature instead of a character")

    @classmethod
    def can_run(cls, context):
        if not common.object_mode(cls, context):
            return False
        if mocap.marker_collection(context) is None:
            return common.refuse(cls, "No C3D markers (Import Mocap a .c3d file first)")
        try:
            mocap.drive_target(context, settings(context).extract.new_arm)
        except SynergistError as exc:
            return common.refuse(cls, str(exc))
        return True

    def gather(self, context):
        rig = mocap.drive_target(context, self.new_arm or settings(context).extract.new_arm)
        return mocap.drive_gather(context, mocap.marker_collection(context), None, rig)

    compute = staticmethod(mocap.drive_compute)

    def apply(self, context, inputs, result):
        rig, action = mocap.drive_apply(context, inputs, result)
        settings(context).extract.armature = rig
        self.report({"INFO"}, f"Baked {action.name} on {rig.name}: {action.get('synergist_rest_pose', '')}")


CLASSES = (SYNERGIST_OT_import_mocap, SYNERGIST_OT_drive_arm)
