"""3D View > Synergist > Import: mocap files (BVH, FBX, C3D markers) and the arm from markers."""

import bpy

from . import common


class SYNERGIST_PT_import(common.SynergistPanel, bpy.types.Panel):
    bl_idname = "SYNERGIST_PT_import"
    bl_label = "Import"
    bl_order = 0

    def draw_panel(self, context, layout, cfg):
        s = cfg.extract
        layout.prop(s, "character")
        layout.prop(s, "rate_mode")
        layout.prop(s, "import_scale")
        col = layout.column(align=True)
        col.prop(s, "drive_arm")
        col.prop(s, "armature")
        if s.armature is None:
            col.prop(s, "new_arm")
        layout.operator("synergist.import_mocap", icon="IMPORT")
        layout.operator("synergist.drive_arm", icon="CON_TRACKTO")


CLASSES = (SYNERGIST_PT_import,)
