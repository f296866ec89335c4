"""3D View > Synergist > Synergies: model order, restarts, extraction, r^2 / VAF and W pictures."""

import bpy

from ..addon.scene import controls, from_motion
from ..addon.bridge import previews
from . import common


def cached_result(obj):
    """The controls object's extraction result (parsed once per stored JSON string)."""
    if obj is None:
        return None
    raw = obj.get(controls.RESULT_KEY)
    return common.cached(f"result {obj.name}", raw, lambda: controls.get_result(obj))


class SYNERGIST_PT_synergies(common.SynergistPanel, bpy.types.Panel):
    bl_idname = "SYNERGIST_PT_synergies"
    bl_label = "Synergies"
    bl_order = 2

    def draw_panel(self, context, layout, cfg):
        s = cfg.extract
        layout.prop(s, "n_mode", expand=True)
        col = layout.column(align=True)
        if s.n_mode == "AUTO":
            col.prop(s, "n_rule")
            if s.n_rule == "VAF":
                col.prop(s, "vaf_threshold")
        else:
            col.prop(s, "n_fixed")
        col.prop(s, "n_max")
        col.prop(s, "restarts")
        col.prop(s, "seed")
        layout.prop(s, "n_override")
        row = layout.row(align=True)
        row.operator("synergist.extract", icon="PLAY")
        row.operator("synergist.from_motion", icon="ARMATURE_DATA")  # issue 13: no EMG needed
        obj = controls.find_controls(context)
        result = cached_result(obj)
        if not result:
            layout.label(text="No extraction yet")
            return
        k = result["n"] - 1
        layout.label(text=f"N = {result['n']} ({result['rule']}): r2 {result['r2'][k]:.3f}, "
                          f"VAF {result['vaf'][k]:.3f}")
        if result.get("motion"):
            layout.label(text=from_motion.panel_line(result))
        for name in (previews.QUALITY_IMAGE, previews.WEIGHTS_IMAGE):
            if bpy.data.images.get(name) is not None:
                layout.template_icon(icon_value=previews.icon_id(name), scale=8.0)


CLASSES = (SYNERGIST_PT_synergies,)
