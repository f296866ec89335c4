"""3D View > Synergist > Coefficients: trial Actions, key reduction, c_i, weights, activations."""

import bpy

from ..addon.scene import controls
from ..addon.bridge import fcurves
from . import common


def _keys_line(obj, action):
    """"<action>: keys per synergy [...] (edited)", recomputed only after an Action changed."""
    def compute():
        counts = [len(fc.keyframe_points) for fc in fcurves.all_fcurves(action, obj)
                  if fc.data_path.startswith('["synergy_')]
        return f"{action.name}: keys per synergy {counts}" + (" (edited)" if controls.is_edited(obj, action) else "")

    return common.cached("keys line", (obj.name, action.name, controls.actions_generation()), compute)


class SYNERGIST_PT_coefficients(common.SynergistPanel, bpy.types.Panel):
    bl_idname = "SYNERGIST_PT_coefficients"
    bl_label = "Coefficients"
    bl_order = 3

    def draw_panel(self, context, layout, cfg):
        s = cfg.extract
        layout.prop(s, "controls")
        obj = controls.find_controls(context)
        if obj is None:
            layout.label(text="Extract synergies to make the controls object")
            return
        active = fcurves.active_action(obj)
        box = layout.box()
        box.label(text="Trials")
        col = box.column(align=True)
        for action in controls.trial_actions(obj):
            op = col.operator("synergist.select_trial", text=action.name,
                              depress=(action == active), icon="ACTION")
            op.action = action.name
        row = layout.row(align=True)
        row.prop(s, "key_tolerance")
        row.operator("synergist.reduce_keys", text="", icon="FILE_REFRESH")
        if active is not None:
            layout.label(text=_keys_line(obj, active))
        n, muscles = controls.n_of(obj), controls.muscles_of(obj)
        col = layout.column(align=True)
        for i in range(1, n + 1):
            col.prop(obj, controls.path(controls.synergy_prop(i)), text=f"c{i}")
        box = layout.box()
        box.label(text="Weights W (muscle x synergy)")
        grid = box.grid_flow(row_major=True, columns=n + 1, even_columns=True, align=True)
        for m in muscles:
            grid.label(text=m)
            for i in range(1, n + 1):
                grid.prop(obj, controls.path(controls.weight_prop(m, i)), text="")
        row = box.row(align=True)
        row.operator("synergist.reset_weights", icon="IPO_CONSTANT")
        row.operator("synergist.key_weights", icon="KEY_HLT")
        box = layout.box()
        box.label(text="Activations a = W c (driven)")
        col = box.column(align=True)
        col.enabled = False
        for m in muscles:
            col.prop(obj, controls.path(controls.activation_prop(m)), text=m, slider=True)
        box.operator("synergist.bake_activations", icon="GRAPH")


CLASSES = (SYNERGIST_PT_coefficients,)
