"""3D View > Synergist > Optimisation: method, DoFs and weights, optimise, r^2 and the c_i picture."""

import bpy

from ..addon.bridge import previews
from ..sim.thesis.description import DOFS
from . import common


class SYNERGIST_PT_optimisation(common.SynergistPanel, bpy.types.Panel):
    bl_idname = "SYNERGIST_PT_optimisation"
    bl_label = "Optimisation"
    bl_order = 5

    def draw_panel(self, context, layout, cfg):
        s = cfg.sim
        layout.prop(s, "opt_method", expand=True)
        box = layout.box()
        box.label(text="Match (targets: keyed frames of the arm bones)")
        for i, dof in enumerate(DOFS):
            row = box.row(align=True)
            row.prop(s, "opt_dofs", index=i, text=dof.capitalize())
            sub = row.row()
            sub.enabled = s.opt_dofs[i]
            sub.prop(s, "opt_weights", index=i, text="Weight")
        if s.opt_method == "KEYFRAMES":
            layout.prop(s, "opt_max_iter")
            layout.prop(s, "opt_key_step")
            row = layout.row(align=True)
            row.prop(s, "opt_reg_orig")
            row.prop(s, "opt_reg_effort")
        row = layout.row(align=True)
        row.operator("synergist.optimise", icon="PLAY")
        row.operator("synergist.restore_backup", text="", icon="LOOP_BACK")
        if not s.opt_has_result:
            layout.label(text="No optimisation yet")
            return
        if s.opt_note:
            layout.label(text=f"Re-keyed: {s.opt_note}", icon="INFO")
        col = layout.column(align=True)
        col.label(text=f"r²       before   after   ({s.opt_seconds:.1f} s)")
        for i, dof in enumerate(DOFS):
            col.label(text=f"{dof:9s} {s.opt_r2_before[i]:7.3f} {s.opt_r2_after[i]:7.3f}")
        if s.opt_image and s.opt_image in bpy.data.images:
            layout.label(text="c_i: original vs new")
            layout.template_icon(icon_value=previews.icon_id(s.opt_image), scale=8.0)


CLASSES = (SYNERGIST_PT_optimisation,)
