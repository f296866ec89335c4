"""Test helper (real bpy): a Mixamo-like T-pose armature built with bpy."""

import bpy

# name, parent, head, tail (m, Blender world: the character faces -Y, its right is -X), roll (rad)
MIXAMO = (
    ("mixamorig:Hips", None, (0, 0, 1.0), (0, 0, 1.1), 0.0),
    ("mixamorig:Spine", "mixamorig:Hips", (0, 0, 1.1), (0, 0, 1.22), 0.0),
    ("mixamorig:Spine1", "mixamorig:Spine", (0, 0, 1.22), (0, 0, 1.34), 0.0),
    ("mixamorig:Spine2", "mixamorig:Spine1", (0, 0, 1.34), (0, 0.01, 1.46), 0.0),
    ("mixamorig:Neck", "mixamorig:Spine2", (0, 0.01, 1.46), (0, 0.0, 1.56), 0.0),
    ("mixamorig:RightShoulder", "mixamorig:Spine2", (-0.03, 0.0, 1.42), (-0.16, 0.01, 1.43), 0.4),
    ("mixamorig:RightArm", "mixamorig:RightShoulder", (-0.16, 0.01, 1.43), (-0.45, 0.01, 1.43), 1.1),
    ("mixamorig:RightForeArm", "mixamorig:RightArm", (-0.45, 0.01, 1.43), (-0.71, 0.01, 1.43), -0.7),
    ("mixamorig:RightHand", "mixamorig:RightForeArm", (-0.71, 0.01, 1.43), (-0.80, 0.01, 1.43), 2.0),
    ("mixamorig:RightHandIndex1", "mixamorig:RightHand", (-0.80, -0.025, 1.43), (-0.84, -0.025, 1.43), 0.0),
    ("mixamorig:RightHandPinky1", "mixamorig:RightHand", (-0.79, 0.03, 1.43), (-0.82, 0.03, 1.43), 0.0),
    ("mixamorig:LeftShoulder", "mixamorig:Spine2", (0.03, 0.0, 1.42), (0.16, 0.01, 1.43), -0.4),
    ("mixamorig:LeftArm", "mixamorig:LeftShoulder", (0.16, 0.01, 1.43), (0.45, 0.01, 1.43), -1.1),
    ("mixamorig:LeftForeArm", "mixamorig:LeftArm", (0.45, 0.01, 1.43), (0.71, 0.01, 1.43), 0.3),
    ("mixamorig:LeftHand", "mixamorig:LeftForeArm", (0.71, 0.01, 1.43), (0.80, 0.01, 1.43), -2.2),
    ("mixamorig:LeftHandIndex1", "mixamorig:LeftHand", (0.80, -0.025, 1.43), (0.84, -0.025, 1.43), 0.0),
    ("mixamorig:LeftHandPinky1", "mixamorig:LeftHand", (0.79, 0.03, 1.43), (0.82, 0.03, 1.43), 0.0),
)


def make_mixamo(name="Mixamo"):
    """A Mixamo-like T-pose armature (quaternion pose bones, odd rolls)."""
    return make_rig(MIXAMO, name)


# Rigify's human metarig (A-pose, arms ~40 deg below horizontal, elbows slightly bent; faces -Y)
RIGIFY = (
    ("spine", None, (0, 0.05, 1.0), (0, 0.06, 1.1), 0.0),
    ("spine.001", "spine", (0, 0.06, 1.1), (0, 0.05, 1.22), 0.0),
    ("spine.002", "spine.001", (0, 0.05, 1.22), (0, 0.04, 1.34), 0.0),
    ("spine.003", "spine.002", (0, 0.04, 1.34), (0, 0.05, 1.5), 0.0),
    ("shoulder.R", "spine.003", (-0.02, -0.02, 1.45), (-0.17, 0.04, 1.47), 0.3),
    ("upper_arm.R", "shoulder.R", (-0.18, 0.03, 1.45), (-0.39, 0.05, 1.27), 0.9),
    ("forearm.R", "upper_arm.R", (-0.39, 0.05, 1.27), (-0.58, 0.0, 1.10), 2.6),
    ("hand.R", "forearm.R", (-0.58, 0.0, 1.10), (-0.64, -0.02, 1.04), -0.5),
    ("f_index.01.R", "hand.R", (-0.645, -0.035, 1.04), (-0.67, -0.04, 1.01), 0.0),
    ("f_pinky.01.R", "hand.R", (-0.62, 0.02, 1.03), (-0.64, 0.02, 1.01), 0.0),
    ("shoulder.L", "spine.003", (0.02, -0.02, 1.45), (0.17, 0.04, 1.47), -0.3),
)

# A CMU BVH skeleton as Blender's importer leaves it (T-pose; here facing +Y, right = +X; Euler)
CMU = (
    ("Hips", None, (0, 0, 0.95), (0, 0, 1.05), 0.0),
    ("LowerBack", "Hips", (0, 0, 1.05), (0, 0, 1.15), 0.0),
    ("Spine", "LowerBack", (0, 0, 1.15), (0, 0, 1.28), 0.0),
    ("Spine1", "Spine", (0, 0, 1.28), (0, 0, 1.42), 0.0),
    ("RightShoulder", "Spine1", (0.0, 0.0, 1.42), (0.17, 0.0, 1.42), 0.0),
    ("RightArm", "RightShoulder", (0.17, 0.0, 1.42), (0.45, 0.0, 1.42), 0.0),
    ("RightForeArm", "RightArm", (0.45, 0.0, 1.42), (0.71, 0.0, 1.42), 0.0),
    ("RightHand", "RightForeArm", (0.71, 0.0, 1.42), (0.80, 0.0, 1.42), 0.0),
    ("LeftShoulder", "Spine1", (0.0, 0.0, 1.42), (-0.17, 0.0, 1.42), 0.0),
)


def make_rig(table, name, rotation_mode=None):
    """An armature from a (name, parent, head, tail, roll) table; ``rotation_mode`` for every pose bone."""
    arm = bpy.data.armatures.new(name)
    rig = bpy.data.objects.new(name, arm)
    bpy.context.scene.collection.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    for bone, parent, head, tail, roll in table:
        eb = arm.edit_bones.new(bone)
        eb.head, eb.tail, eb.roll = head, tail, roll
        if parent:
            eb.parent = arm.edit_bones[parent]
            eb.use_connect = tuple(arm.edit_bones[parent].tail) == tuple(eb.head)
    bpy.ops.object.mode_set(mode="OBJECT")
    if rotation_mode:
        for pb in rig.pose.bones:
            pb.rotation_mode = rotation_mode
    return rig
