"""Sub-panels: the anatomical-angle convention and the rig's detected rest pose (under Import, for
Drive Arm), and the arm model (thesis / MyoArm) with the muscle-path toggle (under Simulation)."""

import bpy

from ..addon.scene import arm_pose
from ..addon.scene.arms import arm_room
from ..sim import rig_pose as RP
from . import common

_CONVENTION_LINES = (
    "ISB (Wu 2005), relative to the chest bone:",
    "shoulder Y-X-Y: plane, elevation +, rotation (int +)",
    "elbow Z-X-Y: flexion +, pronation + (0 = palm fwd)",
    "wrist Z-X-Y: palmar flexion +, ulnar deviation +",
)


def _rest_line(rig, bones=None):
    key = (rig.name, rig.data.name, len(rig.data.bones), tuple(bones or ()))
    return common.cached("rest pose", key, lambda: arm_pose.rest_line(rig, bones))


class SYNERGIST_PT_arm_angles(common.SynergistPanel, bpy.types.Panel):
    bl_idname = "SYNERGIST_PT_arm_angles"
    bl_label = "Anatomical angles"
    bl_parent_id = "SYNERGIST_PT_import"

    def draw_panel(self, context, layout, cfg):
        col = layout.column(align=True)
        for line in _CONVENTION_LINES:
            col.label(text=line)
        rig = cfg.extract.armature
        if rig is None:
            layout.label(text="No armature: Drive Arm makes a demo arm (arms down)")
            return
        layout.label(text=f"Rest pose: {_rest_line(rig)}", icon="ARMATURE_DATA")
        action = rig.animation_data.action if rig.animation_data else None
        if action is not None and "synergist_notes" in action:
            layout.label(text=f"{action.name}: {action['synergist_notes']}"[:160])


class SYNERGIST_PT_arm_model(common.SynergistPanel, bpy.types.Panel):
    bl_idname = "SYNERGIST_PT_arm_model"
    bl_label = "Arm model"
    bl_parent_id = "SYNERGIST_PT_simulation"

    def draw_panel(self, context, layout, cfg):
        s = cfg.sim
        layout.prop(s, "model", expand=True)
        room = arm_room(s.model)
        if not room.FULL_ROTATIONS:
            layout.label(text="Hinge angles on the mapped bones (above)")
            return
        for prop in room.PROTOCOL_SETTINGS:  # MyoArm: All 7 DoF / Thesis protocol
            layout.prop(s, prop)
        if room.MUSCLE_PATHS:
            layout.prop(s, "muscle_paths")
        rig = cfg.extract.armature
        if rig is not None:
            names = (s.bone_upper_arm, s.bone_forearm, s.bone_hand)
            layout.label(text=f"Rest pose: {_rest_line(rig, names)}", icon="ARMATURE_DATA")
        layout.label(text="Clavicle, upper arm, forearm, hand: full 3D rotations")
        layout.label(text=RP.CONVENTION[:60] + "...")


CLASSES = (SYNERGIST_PT_arm_angles, SYNERGIST_PT_arm_model)
