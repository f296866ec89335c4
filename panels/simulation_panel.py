"""3D View > Synergist > Simulation: bone mapping, subject, muscle map, simulate, live, adapt, export."""

import bpy

from ..addon.props.sim import bone_names
from ..addon.scene import armature, live
from ..addon.scene.arms import arm_room
from ..errors import SynergistError
from ..sim.thesis.description import DOFS, MUSCLE_DOF, MOMENT_ARMS_M
from . import common

_BONES = (("bone_upper_arm", "axis_upper_arm", "Upper arm"), ("bone_forearm", "axis_forearm", "Forearm"),
          ("bone_hand", "axis_hand", "Hand"))


def _bone_map_line(rig, names):
    """The "Using ..." line of the bone map, recomputed only when the rig or the names change."""
    def compute():
        try:
            bmap = armature.bone_map(rig, names)
            return f"Using {bmap.kind}: {', '.join(bmap.bones)}", "CHECKMARK"
        except SynergistError as exc:
            return str(exc), "ERROR"

    key = (rig.name, rig.data.name, len(rig.data.bones), names)
    return common.cached("bone map", key, compute)


def _r2_text(values):
    return "  ".join(f"{d[:3]} {v:.3f}" for d, v in zip(DOFS, values))


class SYNERGIST_PT_simulation(common.SynergistPanel, bpy.types.Panel):
    bl_idname = "SYNERGIST_PT_simulation"
    bl_label = "Simulation"
    bl_order = 4

    def draw_panel(self, context, layout, cfg):
        s = cfg.sim
        layout.prop(cfg.extract, "armature")
        rig = cfg.extract.armature
        if rig is None:
            layout.label(text="Pick the character's armature")
            return
        box = layout.box()
        row = box.row()
        row.label(text="Arm bones (empty = auto)")
        row.operator("synergist.detect_bones", text="", icon="VIEWZOOM")
        for bone_prop, axis_prop, label in _BONES:
            row = box.row(align=True)
            row.prop_search(s, bone_prop, rig.data, "bones", text=label)
            row.prop(s, axis_prop, text="")
        text, icon = _bone_map_line(rig, bone_names(s))
        box.label(text=text, icon=icon)
        for line in s.axes_evidence.splitlines():  # Detect Arm Bones' flexion axes and their evidence
            box.label(text=line, icon="EMPTY_AXIS")
        col = layout.column(align=True)
        col.prop(s, "height_m")
        col.prop(s, "mass_kg")
        col.prop(s, "moment_arms")
        box = layout.box()
        box.label(text="Model muscle <- EMG muscle (none: no drive)")
        for k in range(1, 7):
            m = f"m{k}"
            action = "flexor" if MOMENT_ARMS_M[m] > 0 else "extensor"
            box.prop(s, f"emg_{m}", text=f"{m} {MUSCLE_DOF[m]} {action}")
        layout.prop(s, "target_action")
        layout.operator("synergist.simulate", icon="PLAY")
        row = layout.row(align=True)
        row.operator("synergist.show_motion", text="Simulation", depress=s.show_sim).which = "SIM"
        row.operator("synergist.show_motion", text="Target", depress=not s.show_sim).which = "TARGET"
        row = layout.row()
        row.prop(s, "live")
        if s.live:
            row.label(text=f"{s.live_ms:.0f} ms")
            if live.last_error():
                layout.label(text=live.last_error(), icon="ERROR")
        if s.has_result:
            layout.label(text=f"r² {_r2_text(s.r2)}")
            layout.label(text=f"simulated in {s.sim_seconds * 1000:.0f} ms")
        box = layout.box()
        room = arm_room(s.model)
        box.label(text=room.ADAPT_TITLE)
        row = box.row(align=True)
        for prop in room.ADAPT_SETTINGS:
            row.prop(s, prop)
        row = box.row(align=True)
        row.operator("synergist.adapt", icon="MODIFIER")
        row.operator("synergist.adapt_reset", text="", icon="LOOP_BACK")
        if room.adapted(s):
            box.label(text=f"before {_r2_text(s.adapt_r2_before)}")
            box.label(text=f"after  {_r2_text(s.adapt_r2_after)}")
        layout.operator("synergist.export_mjcf", icon="EXPORT")


CLASSES = (SYNERGIST_PT_simulation,)
