"""3D View > Synergist > Optimisation > Throw to Target: the goal (target Empty, release speed in
m/s or +%), the release frame, and the last throw's goal, achieved values and errors."""

import json

import bpy

from ..addon.scene import throw
from . import common


def report_lines(raw):
    """The panel lines of the stored report (parsed once per stored string)."""
    return common.cached("throw report", raw, lambda: throw.report_lines(json.loads(raw)) if raw else [])


class SYNERGIST_PT_throw(common.SynergistPanel, bpy.types.Panel):
    bl_idname = "SYNERGIST_PT_throw"
    bl_label = "Throw to Target"
    bl_parent_id = "SYNERGIST_PT_optimisation"
    bl_order = 1

    def draw_panel(self, context, layout, cfg):
        s = cfg.sim
        layout.prop(s, "throw_goal", expand=True)
        if s.throw_goal == "TARGET":
            layout.prop(s, "throw_target")
        elif s.throw_goal == "SPEED":
            layout.prop(s, "throw_speed_m_s")
        else:
            layout.prop(s, "throw_speed_percent")
        row = layout.row(align=True)
        row.prop(s, "throw_release_frame")
        row.prop(s, "throw_max_iter")
        if s.throw_goal == "TARGET":
            layout.prop(s, "throw_tolerance_m")
        row = layout.row(align=True)
        row.operator("synergist.throw_to_target", icon="PLAY")
        row.operator("synergist.restore_backup", text="", icon="LOOP_BACK")
        lines = report_lines(s.throw_report)
        if not lines:
            layout.label(text="No throw yet")
            return
        col = layout.column(align=True)
        for line in lines:
            col.label(text=line)


CLASSES = (SYNERGIST_PT_throw,)
