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


# --- rigs with the real conventions of /work/shared/data/rig-conventions (issue 18) ----------

def convention(file):
    """The measured conventions of a real rig (rig-conventions/<file>.json; read, never copied)."""
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "rig-conventions" / f"{file}.json"
    assert path.is_file(), f"the shared rig conventions {path} are not there"
    return json.loads(path.read_text())


def _mirror(m, n, c):
    """The 4 x 4 rest matrix ``m`` mirrored across the plane through ``c`` with unit normal ``n``
    (Blender's symmetrize: positions and directions reflected, local X negated)."""
    import mathutils
    import numpy as np

    m = np.array(m, dtype=float)
    S = np.eye(3) - 2.0 * np.outer(n, n)
    out = np.eye(4)
    out[:3, :3] = S @ m[:3, :3] @ np.diag([-1.0, 1.0, 1.0])
    out[:3, 3] = m[:3, 3] - 2.0 * ((m[:3, 3] - c) @ n) * n
    return mathutils.Matrix(out.tolist())


def make_convention_rig(file, name, left, side_names, chest, knuckles=None, rolls=None, rename=None, legs=True):
    """An armature with the measured rest pose of ``file`` (rig-conventions JSON: bones' head, tail,
    rest matrix, rotation mode; the armature object's world matrix), in the file's units.

    ``left`` the unit vector toward the character's left in armature space (the left arm is the
    right one mirrored across the plane through the ``chest`` bone's head); ``side_names`` (right,
    left) substrings of the names; ``knuckles`` {name: (parent, head, tail)} extra finger bones of
    the right hand (mirrored too); ``rolls`` {bone: extra roll rad} (the right arm's and its mirror);
    ``rename`` {name: new name} applied at the end; ``legs`` adds a hips bone with two three-bone
    legs below the chest's missing parents."""
    import mathutils
    import numpy as np

    conv = convention(file)
    bones = conv["bones"]
    n = np.asarray(left, dtype=float)
    c = np.array(bones[chest]["head_local"])
    up = np.array(bones[chest]["tail_local"]) - c
    L = float(np.linalg.norm(up))
    up /= L
    arm = bpy.data.armatures.new(name)
    rig = bpy.data.objects.new(name, arm)
    bpy.context.scene.collection.objects.link(rig)
    rig.matrix_world = mathutils.Matrix(conv["object"]["matrix_world"])
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    eb = arm.edit_bones
    parent = bones[chest]["parent"]
    hips = eb.new("Hips" if legs else parent + "_root")
    hips.head, hips.tail = (c - 2.0 * L * up).tolist(), (c - 1.0 * L * up).tolist()
    mid = eb.new(parent)
    mid.head, mid.tail, mid.parent, mid.use_connect = hips.tail, c.tolist(), hips, True
    rot = {}
    table = [(b, d["parent"], d["head_local"], d["tail_local"], d["matrix_local"]) for b, d in bones.items()]
    for b, p, head, tail, m in list(table)[1:]:
        if side_names[0] in b:
            mm = _mirror(m, n, c)
            table.append((b.replace(*side_names), p.replace(*side_names) if p != chest else p,
                          tuple(mm @ mathutils.Vector((0.0, 0.0, 0.0))),
                          tuple(mm @ mathutils.Vector((0.0, np.linalg.norm(np.subtract(tail, head)), 0.0))), mm))
    for b, p, head, tail, m in table:
        e = eb.new(b)
        e.head, e.tail = head, tail
        e.matrix = mathutils.Matrix(m)
        e.roll += (rolls or {}).get(b.replace(side_names[1], side_names[0]), 0.0)
        rot[b] = p
    for b, p in rot.items():
        eb[b].parent = eb[p]
    for k, (p, head, tail) in (knuckles or {}).items():
        for kk, pp, hh, tt in ((k, p, head, tail),
                               (k.replace(*side_names), p.replace(*side_names),
                                np.subtract(head, 2 * ((np.subtract(head, c)) @ n) * n),
                                np.subtract(tail, 2 * ((np.subtract(tail, c)) @ n) * n))):
            e = eb.new(kk)
            e.head, e.tail, e.parent = tuple(hh), tuple(tt), eb[pp]
    if legs:
        for s in (1.0, -1.0):
            prev, head = hips, c - 2.0 * L * up + s * 0.6 * L * n
            for k, length in enumerate((3.5 * L, 3.5 * L, 1.0 * L)):
                e = eb.new(f"leg{k}{'L' if s > 0 else 'R'}")
                e.head, e.tail, e.parent = tuple(head), tuple(head - length * up), prev
                prev, head = e, head - length * up
    bpy.ops.object.mode_set(mode="OBJECT")
    for pb in rig.pose.bones:
        mode = bones.get(pb.name, bones.get(pb.name.replace(side_names[1], side_names[0]), {})).get("rotation_mode")
        pb.rotation_mode = mode or "QUATERNION"
    for old, new in (rename or {}).items():
        rig.data.bones[old].name = new
    return rig


MIXAMO_KNUCKLES = {  # palm down in the T-pose: world -Y (forward) is armature +Z, so the index has the larger z
    "mixamorig:RightHandIndex1": ("mixamorig:RightHand", (-58.3, -0.9, 6.5), (-61.0, -0.9, 6.5)),
    "mixamorig:RightHandPinky1": ("mixamorig:RightHand", (-57.5, -0.9, 1.0), (-60.0, -0.9, 1.0)),
}


def make_mixamo_real(name="Mixamo", rolls=None, rename=None):
    """The measured Mixamo pitch rig: object scale 0.01 rotated +90 deg about X, ``mixamorig:``
    names, quaternions, the real rest frames (the forearm flexes about local -Z); the left arm
    mirrored across x = 0; index and pinky knuckles (palm down)."""
    return make_convention_rig("mixamo_fbx_pitch", name, (1.0, 0.0, 0.0), ("Right", "Left"), "mixamorig:Spine2",
                               MIXAMO_KNUCKLES, rolls, rename)


def make_ipi_real(name="iPi"):
    """The measured iPi BVH rig: centimetres at object scale 1, ``RShoulder`` the upper arm,
    ``RForearm``, ``RHand``, ``Chest``, XYZ Euler; no fingers. Its armature space has the spine
    along +X; the left arm is the right one mirrored across the chest's z plane (left = +Z, so the
    character faces +Y: up x right = X x -Z)."""
    return make_convention_rig("ipi_bvh_throw", name, (0.0, 0.0, 1.0), ("R", "L"), "Chest")
