"""Export the arm model built from the rig (or the adapted model) as an MJCF file."""

import bpy
from bpy_extras.io_utils import ExportHelper

from ..addon import jobs, simulate_scene
from ..errors import SynergistError
from ..sim import model as sim_model


def export_scene_mjcf(scene, filepath):
    """Write the scene's arm model (adapted if adapted, else from the rig) to ``filepath``."""
    desc = simulate_scene.description(scene, simulate_scene.bone_map(scene))
    return sim_model.export_mjcf(desc, filepath)


class SYNERGIST_OT_export_mjcf(bpy.types.Operator, ExportHelper):
    """Export the muscle-driven arm model (MuJoCo MJCF XML)"""

    bl_idname = "synergist.export_mjcf"
    bl_label = "Export MJCF"
    bl_options = {"REGISTER"}

    filename_ext = ".xml"
    filter_glob: bpy.props.StringProperty(default="*.xml", options={"HIDDEN"})

    def execute(self, context):
        try:
            path = export_scene_mjcf(context.scene, self.filepath)
        except (SynergistError, OSError) as exc:
            self.report({"ERROR"}, jobs.error_line(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Wrote {path}")
        return {"FINISHED"}


CLASSES = (SYNERGIST_OT_export_mjcf,)
