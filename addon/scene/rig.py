"""The demo character's right arm as a Blender armature, keyed from joint angles.

Bones ``upper_arm.R``, ``forearm.R``, ``hand.R`` hang down (-Z) from the shoulder in the
sagittal plane, rolled so that each bone's local X axis is world -Y: a positive rotation about
local X (Euler XYZ, component 0) is flexion, which swings the distal end forward (+X). This
matches the planar convention of ``analysis.demo_data`` (angle 0 = arm hanging down).
"""

import math

import bpy
import numpy as np

from . import armature
from ..bridge import fcurves

BONES = ("upper_arm.R", "forearm.R", "hand.R")
SEGMENTS = ("upper_arm", "forearm", "hand")


def create_arm_rig(name, segment_lengths_m, shoulder_m=(0.0, -0.18, 1.447), collection=None):
    """A new armature object with the three arm bones (lengths in m)."""
    arm = bpy.data.armatures.new(name)
    rig = bpy.data.objects.new(name, arm)
    (collection or bpy.context.scene.collection).objects.link(rig)
    # Edit bones need edit mode; in background mode temp_override is not needed for mode_set.
    view_layer = bpy.context.view_layer
    prev_active = view_layer.objects.active
    view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    head = np.array(shoulder_m, dtype=float)
    parent = None
    for bone_name, seg in zip(BONES, SEGMENTS):
        eb = arm.edit_bones.new(bone_name)
        tail = head + np.array([0.0, 0.0, -segment_lengths_m[seg]])
        eb.head, eb.tail, eb.roll = head.tolist(), tail.tolist(), math.pi / 2
        if parent is not None:
            eb.parent, eb.use_connect = parent, True
        parent, head = eb, tail
    bpy.ops.object.mode_set(mode="OBJECT")
    view_layer.objects.active = prev_active
    for pb in rig.pose.bones:
        pb.rotation_mode = "XYZ"
    return rig


def key_arm_angles(rig, action, q_rad, first_frame=1):
    """Key flexion angles q (T x 3, rad) on the rig's bones into ``action`` and make it the
    rig's Action (through the one angle convention, ``armature.bake_angles``)."""
    q_rad = np.asarray(q_rad, dtype=float)
    fcurves.assign(rig, action)
    bmap = armature.bone_map(rig, BONES)
    armature.bake_angles(bmap, action, first_frame + np.arange(q_rad.shape[0], dtype=float), q_rad)
    return action
