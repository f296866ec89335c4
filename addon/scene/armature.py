"""Map an armature's right arm to the muscle-driven model, and the one angle convention.

Bone mapping: :func:`detect_arm_bones`, the one rig detector, finds (upper arm, forearm, hand) in common rigs
(the demo arm / Rigify metarig ``upper_arm.R``..., generated Rigify ``upper_arm_fk.R``... or
``DEF-upper_arm.R``...,
Mixamo ``mixamorig:RightArm``... with any ``prefix:`` namespace, CMU/BVH ``RightArm``...,
Unreal ``upperarm_r``..., iPi ``RShoulder`` (the upper arm), ``RForearm``, ``RHand``, HumanIK
``Character1_RightArm``..., Daz ``rShldrBend``..., Auto-Rig Pro ``arm_stretch.r``...; a left arm by
the mirrored names; failing names, :func:`arm_by_hierarchy`: the chest -> upper arm -> forearm ->
hand chains by hierarchy and geometry); the panel's bone pickers override it.
:func:`detect_arm` adds the clavicle, the chest bone and the finger knuckles (MyoArm, Drive Arm).

Hinge axes (issue 18): :func:`detect_hinge_axes` measures each hinge's flexion axis from the
target Action (the principal axis, across the bone, of the child bone's local rotation vectors;
``share`` of the rotation variance about it as evidence), signed so that flexion is positive by
the rest geometry (:func:`flexion_references`: the shoulder raises the arm forward and up, the
elbow opens the angle between upper-arm and forearm directions, the wrist turns toward the palm;
the body's up, right and forward axes from the chest bone and the two shoulders), from the
geometry alone when the clip barely moves the joint; snapped to the nearest signed local axis
within :data:`SNAP_MAX_DEG`, else kept as measured ('DETECTED'). Detect Arm Bones stores them.

Angle convention (the hinge angle of a pose bone, rad). Each mapped bone has a flexion axis
``a`` given in the bone's own rest (local) space, default local +X; in Blender that is the
space of ``pose_bone.rotation_*`` (Y along the bone). The pose bone's local rotation, in any
``rotation_mode``, is turned into a unit quaternion q = (w, v) and decomposed swing-twist
about ``a``: the twist is (w, (v.a) a) normalised, and the hinge angle is

    angle = 2 atan2(v . a, w), wrapped to [-pi, pi)

(the swing, any rotation off the hinge, is ignored). Back: angle -> the rotation by ``angle``
about ``a`` (quaternion (cos angle/2, sin angle/2 a)), written in the bone's rotation_mode
(Euler: a rotation about a principal axis is that one Euler component, any order; axis-angle:
(angle, a)). Positive = flexion when ``a`` is chosen so (the demo rig: local X = world -Y, the
model's flexion axis). The model's angle 0 is the rig's rest pose of each bone.

Segment lengths come from the bones (world space, m); masses and inertias from de Leva's
fractions scaled by the subject's mass and height (``sim.thesis.description.default_description``);
the hinge axes of the model from the bones' rest frames (``a`` mapped to world space).
"""

from collections import namedtuple

import mathutils
import numpy as np

from ..bridge import fcurves
from ...errors import SynergistError
from ...sim import rig_pose as RP

SEGMENTS = ("upper_arm", "forearm", "hand")

# Candidate (upper arm, forearm, hand) names, in priority order; matched case-insensitively,
# ignoring a "namespace:" prefix (Mixamo's mixamorig:, mixamorig1:, ...). In a generated Rigify
# rig the FK controls carry the keys (the DEF- bones follow them by constraints).
RIG_PATTERNS = (
    ("rigify", ("upper_arm.R", "forearm.R", "hand.R")),
    ("rigify fk", ("upper_arm_fk.R", "forearm_fk.R", "hand_fk.R")),  # keyed controls first
    ("rigify deform", ("DEF-upper_arm.R", "DEF-forearm.R", "DEF-hand.R")),
    ("mixamo", ("RightArm", "RightForeArm", "RightHand")),
    ("unreal", ("upperarm_r", "lowerarm_r", "hand_r")),  # the UE mannequin
    ("ipi", ("RShoulder", "RForearm", "RHand")),  # iPi Soft BVH: RShoulder is the upper arm
    ("daz", ("rShldrBend", "rForearmBend", "rHand")),  # Daz Genesis 3/8
    ("daz", ("rShldr", "rForeArm", "rHand")),  # Daz Genesis 1/2
    ("auto-rig pro fk", ("c_arm_fk.r", "c_forearm_fk.r", "c_hand_fk.r")),  # keyed controls first
    ("auto-rig pro", ("arm_stretch.r", "forearm_stretch.r", "hand.r")),
    ("generic", ("UpperArm.R", "LowerArm.R", "Hand.R")),
    ("generic", ("upperarm.R", "forearm.R", "hand.R")),
)
# HumanIK names are Mixamo's (RightArm, RightForeArm, RightHand), often behind a "Character1_"
# prefix: a base name that ends in "_" + a candidate name matches it too (:func:`_by_base`).

AXES = {"X": (1.0, 0.0, 0.0), "-X": (-1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0),
        "-Y": (0.0, -1.0, 0.0), "Z": (0.0, 0.0, 1.0), "-Z": (0.0, 0.0, -1.0)}
DEFAULT_AXIS = "X"

EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
ROTATION_PATHS = {"QUATERNION": ("rotation_quaternion", 4), "AXIS_ANGLE": ("rotation_axis_angle", 4)}

BoneMap = namedtuple("BoneMap", "rig bones axes kind")
BoneMap.__doc__ = ("A mapped arm: ``rig`` the armature object, ``bones`` (upper arm, forearm, "
                   "hand) names, ``axes`` three unit flexion axes in bone-local space, ``kind`` "
                   "the detected rig type (or 'manual').")


# The driven bones beyond the three (MyoArm, Drive Arm): candidate names ("prefix:" namespace and
# case ignored), in priority order.
CLAVICLE_NAMES = ("shoulder.R", "DEF-shoulder.R", "ORG-shoulder.R", "RightShoulder", "clavicle_r",
                  "RightCollar", "Clavicle.R", "Shoulder.R", "collar.R", "RClavicle", "rCollar", "c_shoulder.r")
CHEST_NAMES = ("chest", "spine.003", "DEF-spine.003", "ORG-spine.003", "Spine2", "Spine3", "spine_03",
               "Chest", "chestUpper", "spine_02.x", "c_spine_02.x", "Spine1", "UpperChest", "spine.002", "Spine")
INDEX_WORDS = ("index",)
PINKY_WORDS = ("pinky", "little")

ArmBones = namedtuple("ArmBones", "kind chest clavicle upper_arm forearm hand index pinky")
ArmBones.__doc__ = ("Driven bone names of a rig's arm (clavicle, chest, index and pinky may "
                    "be '' when the rig has none) and the detected rig kind.")


def _base(name):
    return name.rsplit(":", 1)[-1].lower()


def left_name(name):
    """The left-side name of a right-side bone name (.R -> .L, Right -> Left, _r -> _l, .r -> .l,
    iPi's RShoulder -> LShoulder, Daz's rHand -> lHand)."""
    for a, b in (("Right", "Left"), ("right", "left"), (".R", ".L"), ("_R", "_L")):  # Character1_RightArm: Right first
        if a in name:
            return name.replace(a, b)
    for a, b in (("_r", "_l"), (".r", ".l")):
        if name.endswith(a):
            return name[:-2] + b
    if len(name) > 2 and name[0] in "Rr" and name[1].isupper():
        return ("L" if name[0] == "R" else "l") + name[1:]
    return name


def _by_base(rig):
    """Bone name lookup by lower-case base name (namespace dropped): exact first, then a prefix
    ending in "_" (HumanIK's Character1_RightArm)."""
    exact = {}
    for b in rig.data.bones:
        exact.setdefault(_base(b.name), b.name)

    def find(name):
        name = name.lower()
        if name in exact:
            return exact[name]
        hits = [v for k, v in exact.items() if k.endswith("_" + name)]
        return hits[0] if len(hits) == 1 else None

    return find


def detect_arm_bones(rig, side="R"):
    """(kind, (upper arm, forearm, hand) bone names) of the ``side`` ("R" or "L") arm of armature
    ``rig``: the one rig detector (RIG_PATTERNS, a left arm by :func:`left_name`; failing names,
    :func:`arm_by_hierarchy`, kind "hierarchy")."""
    if side == "R":
        _check_rig(rig)
    find = _by_base(rig)
    for kind, names in RIG_PATTERNS:
        found = [find(n if side == "R" else left_name(n)) for n in names]
        if all(found):
            return kind, tuple(found)
    arms = arm_by_hierarchy(rig)
    if arms is not None:
        return "hierarchy", arms[side]
    if side != "R":
        raise SynergistError(f"armature {rig.name}: no left arm found (looked for e.g. upper_arm.L, "
                             "mixamorig:LeftArm, LeftArm, and a chest -> upper arm -> forearm -> hand chain)")
    raise SynergistError(f"armature {rig.name}: no right arm found (looked for e.g. upper_arm.R, "
                         "DEF-upper_arm.R, mixamorig:RightArm, RightArm, RShoulder, upperarm_r, and a chest -> "
                         "upper arm -> forearm -> hand chain); pick the bones in the panel")


CHAIN_MIN_SHARE = 0.12  # an arm chain (upper arm + forearm + hand) is at least this share of the rig's extent
CHAIN_RATIO = (0.3, 3.0)  # upper arm / forearm length ratio (a real Mixamo pitch rig: 0.54)


def _single_path(bone):
    """``bone`` and its descendants while each has exactly one child."""
    path = [bone]
    while len(path[-1].children) == 1:
        path.append(path[-1].children[0])
    return path


def arm_by_hierarchy(rig):
    """{"R": (upper arm, forearm, hand), "L": (...)} found by hierarchy and geometry, or None: the
    deepest bone with two mirrored limb branches (the chest, deeper than the hips), each a chain of
    single children (an optional clavicle, upper arm, forearm, hand; the hand is the bone with
    the fingers, else the third of the chain), at least :data:`CHAIN_MIN_SHARE` of the rig's
    extent long, upper arm / forearm within :data:`CHAIN_RATIO`; the right arm is the one at
    negative x in armature space (Blender's convention: the character faces -Y)."""
    bones = rig.data.bones
    if not len(bones):
        return None
    pts = np.array([tuple(b.head_local) for b in bones] + [tuple(b.tail_local) for b in bones])
    extent = float(np.max(pts.max(axis=0) - pts.min(axis=0)))
    best = None
    for branch in bones:
        chains = []
        for child in branch.children:
            path = _single_path(child)
            end = path[-1]
            if len(end.children) >= 2 and len(path) >= 3:
                chain = path[-3:]
            elif len(path) >= 3:
                chain = path[:3] if len(path) == 3 else path[1:4]
            else:
                continue
            lengths = [b.length for b in chain]
            if sum(lengths) < CHAIN_MIN_SHARE * extent or lengths[1] <= 0:
                continue
            if not CHAIN_RATIO[0] <= lengths[0] / lengths[1] <= CHAIN_RATIO[1]:
                continue
            chains.append(chain)
        left = [c for c in chains if c[2].head_local.x > 0]
        right = [c for c in chains if c[2].head_local.x < 0]
        if left and right:
            depth = len(ancestors(branch))
            if best is None or depth > best[0]:
                best = (depth, right[0], left[0])
    if best is None:
        return None
    return {"R": tuple(b.name for b in best[1]), "L": tuple(b.name for b in best[2])}


def has_arm(rig, side):
    try:
        detect_arm_bones(rig, side)
        return True
    except SynergistError:
        return False


def ancestors(bone):
    """The parents of ``bone``, nearest first."""
    out, b = [], bone.parent
    while b is not None:
        out.append(b)
        b = b.parent
    return out


def _knuckle(hand, words):
    """The shallowest descendant of ``hand`` whose name contains one of ``words``."""
    best = None
    stack = [(c, 1) for c in hand.children]
    while stack:
        b, depth = stack.pop()
        if any(w in _base(b.name) for w in words) and (best is None or depth < best[1]):
            best = (b, depth)
        stack.extend((c, depth + 1) for c in b.children)
    return best[0].name if best else ""


def detect_arm(rig, bones=None, side="R"):
    """:data:`ArmBones` of armature ``rig``'s ``side`` ("R" or "L") arm: the three of
    :func:`bone_map` / :func:`detect_arm_bones`, the clavicle among the upper arm's three nearest
    parents, the chest (the thorax the angles are relative to; else the bone the arm hangs from)
    and the finger knuckles; ``bones``: (upper arm, forearm, hand) names from the panel (empty:
    auto-detect; right arm only)."""
    if side == "R":
        bmap = bone_map(rig, bones)
        kind, names = bmap.kind, bmap.bones
    else:
        kind, names = detect_arm_bones(rig, side)
    data = rig.data.bones
    upper = data[names[0]]
    wanted = {(n if side == "R" else left_name(n)).lower() for n in CLAVICLE_NAMES}
    clav = ""
    for anc in ancestors(upper)[:3]:
        if _base(anc.name) in wanted:
            clav = anc.name
            break
    if not clav and upper.parent is not None and len(upper.parent.children) == 1 and upper.parent.parent is not None \
            and len(upper.parent.parent.children) >= 2:  # unnamed: a lone parent below the branch is the clavicle
        clav = upper.parent.name
    root = data[clav] if clav else upper
    chest = ""
    anc = ancestors(root)
    for name in CHEST_NAMES:
        hit = [a for a in anc if _base(a.name) == name.lower()]
        if hit:
            chest = hit[0].name
            break
    if not chest and anc:  # an unnamed parent: the bone the arm hangs from is the thorax
        chest = anc[0].name
    hand = data[names[2]]
    return ArmBones(kind, chest, clav, *names, _knuckle(hand, INDEX_WORDS), _knuckle(hand, PINKY_WORDS))


def _check_rig(rig):
    if rig is None or getattr(rig, "type", None) != "ARMATURE":
        raise SynergistError(f"object {getattr(rig, 'name', rig)!r} is not an armature")


def axis_vector(axis):
    """A unit 3-vector from an axis name ('X', '-Y', ...) or a 3-sequence."""
    if isinstance(axis, str):
        if axis not in AXES:
            raise SynergistError(f"hinge axis {axis!r} is not one of {', '.join(AXES)}")
        return np.array(AXES[axis])
    a = np.asarray(axis, dtype=float).ravel()
    n = np.linalg.norm(a) if a.size == 3 else 0.0
    if not np.isfinite(n) or n < 1e-9:
        raise SynergistError(f"hinge axis {tuple(np.ravel(axis))!r} is not a non-zero 3-vector")
    return a / n


def bone_map(rig, bones=None, axes=None):
    """The :data:`BoneMap` of ``rig``: ``bones`` (3 names; empty names are auto-detected) and
    ``axes`` (3 axis names or vectors in bone-local space; default local X)."""
    _check_rig(rig)
    bones = list(bones or ("", "", ""))
    kind = "manual"
    if not all(bones):
        kind, found = detect_arm_bones(rig)
        bones = [b or f for b, f in zip(bones, found)]
    for seg, name in zip(SEGMENTS, bones):
        if name not in rig.data.bones:
            raise SynergistError(f"armature {rig.name}: no bone {name!r} for the {seg}")
    if len(set(bones)) != 3:
        raise SynergistError(f"armature {rig.name}: the arm bones {bones} must be three different bones")
    axes = [axis_vector(a) for a in (axes or (DEFAULT_AXIS,) * 3)]
    return BoneMap(rig, tuple(bones), tuple(axes), kind)


# --- segment geometry ------------------------------------------------------------------

UPPER_ARM_MAX_M = 1.0  # the arm description's largest segment (sim/thesis/description.py)


def segment_lengths(bmap):
    """{"upper_arm", "forearm", "hand"} -> bone length in world space (m)."""
    mw = bmap.rig.matrix_world
    out = {}
    for seg, name in zip(SEGMENTS, bmap.bones):
        b = bmap.rig.data.bones[name]
        out[seg] = float((mw @ b.tail_local - mw @ b.head_local).length)
        if out[seg] <= 0:
            raise SynergistError(f"armature {bmap.rig.name}: bone {name} has zero length")
    if out["upper_arm"] > UPPER_ARM_MAX_M:
        raise SynergistError(f"armature {bmap.rig.name}: the upper arm {bmap.bones[0]} is {out['upper_arm']:.2f} m long: "
                             f"the rig is in centimetres (import it with scale 0.01, or scale the armature object by 0.01)"
                             if out["upper_arm"] / 100 < UPPER_ARM_MAX_M else
                             f"armature {bmap.rig.name}: the upper arm {bmap.bones[0]} is {out['upper_arm']:.2f} m long "
                             f"(at most {UPPER_ARM_MAX_M} m): scale the armature object to metres")
    return out


def hinge_axes_world(bmap):
    """The three flexion axes in world space (unit, 3 x 3 array, one row per bone), from the
    bones' rest frames."""
    rows = []
    for name, a in zip(bmap.bones, bmap.axes):
        m = bmap.rig.matrix_world.to_3x3() @ bmap.rig.data.bones[name].matrix_local.to_3x3()
        v = np.array(m @ mathutils.Vector(a), dtype=float)
        rows.append(v / np.linalg.norm(v))
    return np.array(rows)


# --- hinge axes from the rig (issue 18) -------------------------------------------------

HINGES = ("shoulder", "elbow", "wrist")
MOTION_MIN_DEG = 5.0  # a joint the clip moves less than this (range about its principal axis) gets the geometry's axis
SNAP_MAX_DEG = 25.0  # a measured axis further than this from every signed local axis stays as measured
# ... and so does one the rest geometry agrees with better than with the snapped local axis (by more than
# this): a rig built to flex about a local axis (Mixamo's -Z) has its geometry near that axis, a rig with
# arbitrary bone rolls does not (snapping there replaced axes measured 1-2 deg from the truth by a local
# axis 10-13 deg off: world elbow r^2 0.81)
SNAP_GEOMETRY_MARGIN_DEG = 3.0
SNAP_CLOSE_DEG = 5.0  # a measured axis this close to a local axis is that axis (measurement noise): snapped
BENT_DEG = 15.0  # an elbow bent more than this at rest flexes about upper arm x forearm

HingeAxis = namedtuple("HingeAxis", "name vector measured off_deg share range_deg source")
HingeAxis.__doc__ = ("One hinge's detected flexion axis: ``name`` the nearest signed local axis ('-Z') or "
                     "'DETECTED' when it is not snapped (detect_hinge_axes); ``vector`` the axis to use (bone-local "
                     "unit 3-vector), ``measured`` the measured one, ``off_deg`` the angle between the two (deg), "
                     "``share`` the motion's rotation variance about it (0..1, None from geometry), ``range_deg`` "
                     "its range over the clip (deg), ``source`` 'motion' or 'geometry'.")


def _unit(v):
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else v * 0.0


def _rest_frame(rig, name):
    """The bone's rest orientation in world space (3 x 3, orthonormal columns: local X, Y, Z)."""
    m = np.array(rig.matrix_world.to_3x3() @ rig.data.bones[name].matrix_local.to_3x3(), dtype=float)
    return m / np.linalg.norm(m, axis=0, keepdims=True)


def _head(rig, name):
    return np.array(rig.matrix_world @ rig.data.bones[name].head_local, dtype=float)


def body_axes(rig, arm, other=None, side="R"):
    """(up, right, forward) unit world vectors of the character from its rest pose: up along the
    chest bone (else world Z), right from the other arm's shoulder to this one's (``other``: the
    other side's upper-arm name; else from the chest to the shoulder; else world -X) for a right
    ``arm`` (an :data:`ArmBones`; ``side`` "L": a left arm), forward = up x right."""
    mw = rig.matrix_world
    up = np.array([0.0, 0.0, 1.0])
    if arm.chest:
        b = rig.data.bones[arm.chest]
        up = _unit(np.array(mw @ b.tail_local, dtype=float) - np.array(mw @ b.head_local, dtype=float))
    lat = None
    if other:
        lat = _head(rig, arm.upper_arm) - _head(rig, other)
    elif arm.chest:
        lat = _head(rig, arm.upper_arm) - _head(rig, arm.chest)
    lat = _unit(lat - (lat @ up) * up) if lat is not None else np.zeros(3)
    if not np.any(lat):
        lat = np.array([-1.0, 0.0, 0.0]) if side == "R" else np.array([1.0, 0.0, 0.0])
    right = lat if side == "R" else -lat
    return up, right, _unit(np.cross(up, right))


def flexion_references(rig, arm, other=None, side="R"):
    """The three world flexion axes the rest geometry implies (rows: shoulder, elbow, wrist): a
    rotation by a positive angle about each is flexion. Shoulder: the upper arm raised forward
    and up (upper arm x (forward + up)); elbow: the angle between upper-arm and forearm directions
    opens (upper arm x forearm when bent at rest, else forearm x forward: the hand comes forward);
    wrist: the hand turns toward the palm (hand x palm normal; the palm from the index and pinky
    knuckles, else forward)."""
    up, right, fwd = body_axes(rig, arm, other, side)
    u, f, h = (_rest_frame(rig, n)[:, 1] for n in (arm.upper_arm, arm.forearm, arm.hand))
    shoulder = np.cross(u, _unit(fwd + up))
    bent = np.cross(u, f)
    elbow = bent if np.linalg.norm(bent) > np.sin(np.radians(BENT_DEG)) else np.cross(f, fwd)
    palm = fwd
    if arm.index and arm.pinky:
        s = _head(rig, arm.pinky) - _head(rig, arm.index)
        p = np.cross(h, s) if side == "R" else np.cross(s, h)
        if np.linalg.norm(p) > 1e-6 * max(np.linalg.norm(s), 1e-12):
            palm = _unit(p)
    wrist = np.cross(h, palm)
    refs = []
    for d, n in zip((u, f, h), (shoulder, elbow, wrist)):
        n = n - (n @ d) * d  # a flexion axis is across the bone
        refs.append(_unit(n) if np.linalg.norm(n) > 1e-6 else _unit(np.cross(d, fwd)))
    return np.array(refs)


def rotation_vectors(quats):
    """Rotation vectors (T x 3: axis x angle, rad) of unit quaternions (T x 4, w x y z)."""
    q = np.atleast_2d(np.asarray(quats, dtype=float))
    q = np.where(q[:, :1] < 0, -q, q)
    s = np.linalg.norm(q[:, 1:], axis=1)
    ang = 2.0 * np.arctan2(s, q[:, 0])
    return q[:, 1:] * np.where(s > 1e-12, ang / np.maximum(s, 1e-12), 2.0)[:, None]


def motion_axis(quats):
    """(axis (3,), share, range deg, mean projection rad) of a bone's local rotations ``quats``
    (T x 4) relative to its rest: the principal axis of their rotation vectors (PCA about the
    mean) across the bone (a flexion axis is never the bone's own Y: a pitch's humeral and
    forearm rotation about it are the twist the hinge ignores), the share of the whole rotation
    variance along it, the range of the projections on it."""
    r = rotation_vectors(quats)
    d = r - r.mean(axis=0)
    across = d[:, [0, 2]]
    cov = across.T @ across / max(len(r) - 1, 1)
    vals, vecs = np.linalg.eigh(cov)
    axis = np.array([vecs[0, -1], 0.0, vecs[1, -1]])
    total = float(np.sum(d * d) / max(len(r) - 1, 1))
    share = float(vals[-1] / total) if total > 1e-15 else 0.0
    proj = r @ axis
    return axis, share, float(np.degrees(proj.max() - proj.min())), float(proj.mean())


def snap_axis(vector):
    """(name, off deg) of the signed local axis nearest the unit ``vector``."""
    v = _unit(vector)
    name = max(AXES, key=lambda k: float(np.dot(AXES[k], v)))
    return name, float(np.degrees(np.arccos(np.clip(np.dot(AXES[name], v), -1.0, 1.0))))


def detect_hinge_axes(rig, arm, action=None, frames=None, other=None, side="R"):
    """The three :data:`HingeAxis` (shoulder, elbow, wrist) of the arm ``arm`` (an :data:`ArmBones`)
    of ``rig``: the principal axis of each child bone's local rotation over ``action`` at
    ``frames`` (:func:`motion_axis`), or, when the clip moves the joint less than
    :data:`MOTION_MIN_DEG` (or there is no Action), the axis the rest geometry implies
    (:func:`flexion_references`); signed so that flexion is positive (the measured axis turned
    toward the geometry's; across it, toward the clip's mean), then snapped to the nearest signed
    local axis when that is within :data:`SNAP_CLOSE_DEG`, or within :data:`SNAP_MAX_DEG` and the
    rest geometry's axis is no further from it than from the measured one (+ :data:`SNAP_GEOMETRY_MARGIN_DEG`)."""
    refs = flexion_references(rig, arm, other, side)
    out = []
    for bone, ref in zip((arm.upper_arm, arm.forearm, arm.hand), refs):
        rest = _rest_frame(rig, bone)
        ref_local = rest.T @ ref
        axis, share, rng, source = ref_local, None, 0.0, "geometry"
        if action is not None and frames is not None and len(frames) > 1:
            mode = rig.pose.bones[bone].rotation_mode
            quats = values_to_quats(_bone_values(rig, action, bone, np.asarray(frames, dtype=float)), mode)
            a, sh, rng_m, mean = motion_axis(quats)
            if rng_m >= MOTION_MIN_DEG:
                c = float(a @ ref_local)
                sign = np.sign(c) if abs(c) > 0.2 else (np.sign(mean) or 1.0)
                axis, share, rng, source = a * sign, sh, rng_m, "motion"
        axis = _unit(axis)
        name, off = snap_axis(axis)
        snap = off <= SNAP_MAX_DEG
        if snap and source == "motion" and off > SNAP_CLOSE_DEG:
            g = _unit(ref_local)
            g = g if float(g @ axis) >= 0 else -g
            deg = lambda u: float(np.degrees(np.arccos(np.clip(float(np.asarray(u) @ g), -1.0, 1.0))))  # noqa: E731
            snap = deg(AXES[name]) <= deg(axis) + SNAP_GEOMETRY_MARGIN_DEG
        vector = np.array(AXES[name]) if snap else axis
        out.append(HingeAxis(name if snap else "DETECTED", vector, axis, off, share, rng, source))
    return out


def axis_line(hinge, h):
    """One line of evidence for the panel and the report: 'elbow -Z (motion, share 1.00, 55 deg, 6 deg off)'."""
    what = f"{h.source}, share {h.share:.2f}, range {h.range_deg:.0f}°" if h.share is not None else h.source
    name = h.name if h.name != "DETECTED" else "({:.2f}, {:.2f}, {:.2f})".format(*h.vector)
    warn = f"; the nearest axis {snap_axis(h.measured)[0]} is {h.off_deg:.0f}° off" if h.name == "DETECTED" else \
        f", {h.off_deg:.0f}° off"
    return f"{hinge} {name} ({what}{warn})"


def description_from_rig(bmap, height_m=1.769, mass_kg=72.4):
    """The model description (``sim.thesis.description``) of the mapped arm: segment lengths from
    the bones, de Leva masses/inertias for ``mass_kg`` (kg) and ``height_m`` (m), the hinge
    axes from the bones' rest frames and the shoulder at the upper arm's head (world, m)."""
    from ...sim.thesis import description

    desc = description.default_description(height_m=height_m, mass_kg=mass_kg,
                                           segment_lengths_m=segment_lengths(bmap))
    for d, axis in zip(desc["dofs"], hinge_axes_world(bmap)):
        d["axis"] = [float(x) for x in axis]
    head = bmap.rig.matrix_world @ bmap.rig.data.bones[bmap.bones[0]].head_local
    desc["shoulder_pos_m"] = [float(x) for x in head]
    desc["rig"] = {"object": bmap.rig.name, "bones": list(bmap.bones),
                   "axes_local": [[float(x) for x in a] for a in bmap.axes], "kind": bmap.kind}
    return desc


# --- the angle convention --------------------------------------------------------------

def hinge_angles(quats, axis):
    """Swing-twist hinge angles (rad, in [-pi, pi)) of unit quaternions ``quats`` (T x 4,
    w x y z) about ``axis`` (bone-local unit vector)."""
    q = np.atleast_2d(np.asarray(quats, dtype=float))
    a = axis_vector(axis)
    ang = 2.0 * np.arctan2(q[:, 1:] @ a, q[:, 0])
    return (ang + np.pi) % (2 * np.pi) - np.pi  # q and -q give the same angle


def rotation_channels(rotation_mode):
    """(data path suffix, number of components) of a pose bone's rotation in ``rotation_mode``."""
    if rotation_mode in ROTATION_PATHS:
        return ROTATION_PATHS[rotation_mode]
    if rotation_mode in EULER_ORDERS:
        return "rotation_euler", 3
    raise SynergistError(f"rotation mode {rotation_mode!r} is not supported")


def values_to_quats(values, rotation_mode):
    """Unit quaternions (T x 4) from rotation values (T x 3 or T x 4) in ``rotation_mode``."""
    v = np.atleast_2d(np.asarray(values, dtype=float))
    if rotation_mode == "QUATERNION":
        n = np.linalg.norm(v, axis=1, keepdims=True)
        return np.where(n > 1e-12, v / np.maximum(n, 1e-12), [[1.0, 0.0, 0.0, 0.0]])
    if rotation_mode == "AXIS_ANGLE":
        out = []
        for ang, *ax in v:
            out.append(tuple(mathutils.Quaternion(mathutils.Vector(ax).normalized(), ang))
                       if np.linalg.norm(ax) > 1e-12 else (1.0, 0.0, 0.0, 0.0))
        return np.array(out)
    rotation_channels(rotation_mode)
    return np.array([tuple(mathutils.Euler(row, rotation_mode).to_quaternion()) for row in v])


def angles_to_values(angles, axis, rotation_mode):
    """Rotation values (T x 3 or T x 4) in ``rotation_mode`` for hinge ``angles`` (T,) rad
    about the bone-local ``axis`` (the inverse of the convention)."""
    ang = np.asarray(angles, dtype=float).ravel()
    a = axis_vector(axis)
    if rotation_mode == "QUATERNION":
        return np.column_stack([np.cos(ang / 2), np.outer(np.sin(ang / 2), a)])
    if rotation_mode == "AXIS_ANGLE":
        return np.column_stack([ang, np.tile(a, (ang.size, 1))])
    rotation_channels(rotation_mode)
    principal = np.flatnonzero(np.abs(a) > 1 - 1e-12)
    if principal.size == 1:  # one Euler component, continuous for any angle
        out = np.zeros((ang.size, 3))
        out[:, principal[0]] = np.sign(a[principal[0]]) * ang
        return out
    out, prev = [], None
    for x in ang:
        e = mathutils.Quaternion(mathutils.Vector(a), x).to_euler(rotation_mode, *(() if prev is None else (prev,)))
        out.append(tuple(e))
        prev = e
    return np.array(out)


def pose_angle(pose_bone, axis=DEFAULT_AXIS):
    """The hinge angle (rad) of ``pose_bone``'s current local rotation about ``axis``."""
    mode = pose_bone.rotation_mode
    path, _ = rotation_channels(mode)
    return float(hinge_angles(values_to_quats([tuple(getattr(pose_bone, path))], mode), axis)[0])


def set_pose_angle(pose_bone, angle, axis=DEFAULT_AXIS):
    """Set ``pose_bone``'s local rotation to ``angle`` (rad) about ``axis`` (its own mode)."""
    mode = pose_bone.rotation_mode
    path, _ = rotation_channels(mode)
    setattr(pose_bone, path, tuple(angles_to_values([angle], axis, mode)[0]))


# --- actions: targets and baking -------------------------------------------------------

def _bone_path(bone, suffix):
    return f'pose.bones["{bone}"].{suffix}'


def _bone_values(rig, action, bone, frames):
    """Rotation values (T x k) of ``bone`` at ``frames`` from ``action``'s F-curves; channels
    without a curve keep the pose bone's current value."""
    pb = rig.pose.bones[bone]
    path, k = rotation_channels(pb.rotation_mode)
    current = tuple(getattr(pb, path))
    out = np.empty((len(frames), k))
    for i in range(k):
        fc = fcurves.find(action, _bone_path(bone, path), index=i, id_data=rig) if action else None
        out[:, i] = fcurves.evaluate(fc, frames) if fc is not None else current[i]
    return out


def target_angles(bmap, action, frames):
    """Hinge angles (T x 3, rad: shoulder, elbow, wrist) of the mapped bones in ``action`` at
    scene ``frames``, converted with the convention (module doc)."""
    frames = np.asarray(frames, dtype=float).ravel()
    cols = []
    for bone, axis in zip(bmap.bones, bmap.axes):
        mode = bmap.rig.pose.bones[bone].rotation_mode
        cols.append(np.unwrap(hinge_angles(values_to_quats(_bone_values(bmap.rig, action, bone, frames), mode), axis)))
    return np.column_stack(cols)


def keyed_frames(bmap, action):
    """Sorted frames (float) at which ``action`` keys a rotation channel of a mapped bone."""
    frames = set()
    for bone in bmap.bones:
        path, k = rotation_channels(bmap.rig.pose.bones[bone].rotation_mode)
        for i in range(k):
            fc = fcurves.find(action, _bone_path(bone, path), index=i, id_data=bmap.rig)
            if fc is not None:
                frames.update(fcurves.read_keys(fc)[0].tolist())
    return np.array(sorted(frames), dtype=float)


def quats_to_values(quats, rotation_mode, after=None):
    """Rotation values (T x 3 or T x 4) in ``rotation_mode`` for unit quaternions (T x 4),
    continuous over T (quaternion hemisphere and Euler branch follow the previous frame);
    ``after``: the values of the frame before the first (the rest of a clip whose start is
    kept), which the first frame follows."""
    q = np.atleast_2d(np.asarray(quats, dtype=float)).copy()
    if after is not None and rotation_mode != "AXIS_ANGLE":
        lead = np.asarray(after, dtype=float)[None]
        if rotation_mode == "QUATERNION":
            return RP.hemisphere_continuous(np.concatenate([lead, q]))[1:]
        rotation_channels(rotation_mode)
        out, prev = [], mathutils.Euler(tuple(lead[0]), rotation_mode)
        for row in q:
            prev = mathutils.Quaternion(row).to_euler(rotation_mode, prev)
            out.append(tuple(prev))
        return np.array(out).reshape(-1, 3)
    if rotation_mode == "QUATERNION":
        return RP.hemisphere_continuous(q)
    if rotation_mode == "AXIS_ANGLE":
        out = []
        for row in q:
            axis, ang = mathutils.Quaternion(row).to_axis_angle()
            out.append((ang, *axis))
        return np.array(out)
    rotation_channels(rotation_mode)
    out, prev = [], None
    for row in q:
        e = mathutils.Quaternion(row).to_euler(rotation_mode, *(() if prev is None else (prev,)))
        out.append(tuple(e))
        prev = e
    return np.array(out)


def _qmul(p, q):
    """Hamilton products of quaternion arrays (T x 4, w x y z)."""
    pw, pv, qw, qv = p[:, :1], p[:, 1:], q[:, :1], q[:, 1:]
    return np.column_stack([pw * qw - np.sum(pv * qv, axis=1, keepdims=True),
                            pw * qv + qw * pv + np.cross(pv, qv)])


def swing_quats(quats, axis):
    """The swing S (T x 4) of ``quats`` = S T about the bone-local ``axis`` (T the twist, the
    hinge rotation of the convention): what the pose does off the hinge."""
    q = np.atleast_2d(np.asarray(quats, dtype=float))
    a = axis_vector(axis)
    twist = np.column_stack([q[:, 0], np.outer(q[:, 1:] @ a, a)])
    n = np.linalg.norm(twist, axis=1, keepdims=True)
    twist = np.where(n > 1e-12, twist / np.maximum(n, 1e-12), [[1.0, 0.0, 0.0, 0.0]])
    twist_inv = twist * np.array([1.0, -1.0, -1.0, -1.0])
    return _qmul(q, twist_inv)


def bake_angles(bmap, action, frames, q, swing_from=None):
    """Write hinge angles ``q`` (T x 3, rad) at ``frames`` into ``action`` as LINEAR keys on
    every rotation channel of the mapped bones (the bones' own rotation modes).

    ``swing_from``: an Action whose rotations off the hinge (the swing of each bone, e.g. the
    mocap's shoulder abduction and arm rotation) are kept, so only the muscle-driven hinge
    angle changes: pose = swing(target) * twist(q). None: pure hinge rotations."""
    frames = np.asarray(frames, dtype=float).ravel()
    q = np.asarray(q, dtype=float)
    if q.shape != (frames.size, 3):
        raise SynergistError(f"bake: angles of shape {q.shape} do not match {frames.size} frames x 3 DoFs")
    for j, (bone, axis) in enumerate(zip(bmap.bones, bmap.axes)):
        mode = bmap.rig.pose.bones[bone].rotation_mode
        path, k = rotation_channels(mode)
        if swing_from is None:
            values = angles_to_values(q[:, j], axis, mode)
        else:
            swing = swing_quats(values_to_quats(_bone_values(bmap.rig, swing_from, bone, frames), mode), axis)
            if np.all(np.abs(swing[:, 0]) > 1.0 - 1e-12):  # a pure hinge motion: nothing to keep
                values = angles_to_values(q[:, j], axis, mode)
            else:
                twist = angles_to_values(q[:, j], axis, "QUATERNION")
                values = quats_to_values(_qmul(swing, twist), mode)
        for i in range(k):
            fc = fcurves.ensure(action, _bone_path(bone, path), index=i, group=bone, id_data=bmap.rig)
            fcurves.set_key_values(fc, frames, values[:, i])
    return action
