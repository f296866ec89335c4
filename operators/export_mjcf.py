"""Export the arm model built from the rig (or the adapted model) as an MJCF file."""

import bpy
from bpy_extras.io_utils import ExportHelper

from ..addon import jobs
from ..addon.scene import simulate
from ..sim.thesis import model as sim_model
from . import common


def export_scene_mjcf(scene, filepath):
    """Write the scene's arm model (adapted if adapted, else from the rig) to ``filepath``."""
    desc = simulate.description(scene, simulate.bone_map(scene))
    return sim_model.export_mjcf(desc, filepath)


class SYNERGIST_OT_export_mjcf(ExportHelper, jobs.Operator, bpy.types.Operator):
    """Export the muscle-driven arm model (MuJoCo MJCF XML)"""

    bl_idname = "synergist.export_mjcf"
    bl_label = "Export MJCF"
    bl_options = {"REGISTER"}

    filename_ext = ".xml"
    filter_glob: bpy.props.StringProperty(default="*.xml", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        return common.has_rig(cls, context)

    def run(self, context):
        path = export_scene_mjcf(context.scene, self.filepath)
        self.report({"INFO"}, f"Wrote {path}")


CLASSES = (SYNERGIST_OT_export_mjcf,)
