"""Anatomical joint angles (ISB) or MoBL-ARMS coordinates -> a character rig's bone rotations (bpy-free).

Everything here is numpy/scipy (no bpy, no mathutils); rotations are 3 x 3 matrices, angles rad.
All matrices are in the rig's *armature space* (Blender's ``bone.matrix_local`` space).

**Anatomical frames.** Each segment (thorax, humerus, forearm, hand) has an ISB frame
(Wu et al. 2005; columns X forward, Y up/proximal, Z right/lateral; :mod:`analysis.angles.frames`)
that is rigidly fixed to its bone: ``A_s = P_b C_b`` with ``P_b`` the bone's posed rotation and
``C_b = M_b^-1 A_s_rest`` constant (``M_b`` its rest rotation). The rest frames ``A_s_rest`` come
from the rig's own rest pose (:func:`rest_arm`):

- thorax: Y along the chest bone (head -> tail; no chest bone: the armature's +Z); Z towards the
  right upper arm's head, made perpendicular to Y (no chest bone: from the armature origin);
  X = Y x Z (forward).
- humerus, forearm, hand: Y from the bone's tail to its head (proximal); the humerus's X is the
  thorax's forward direction made perpendicular to Y (zero axial rotation in the rest pose), or,
  when the rest elbow is bent by more than 5 deg, Z is the normal of the upper-arm/forearm plane
  (the bend is a flexion); the forearm's and hand's Z is the radial direction: index knuckle
  minus little-finger knuckle when the rig has finger bones, else the thorax's forward
  direction (thumb forward: palms down in a T-pose or A-pose, palms in with the arms down).
  X = Y x Z for those.

So the rest pose is whatever the character was modelled in (T-pose, A-pose, arms down): its ISB
angles (:attr:`RestArm.rest_angles`, e.g. elevation 90 deg and pronation 90 deg in a palms-down
T-pose) are measured, not assumed, and :func:`classify_rest` names it from the upper arm's
elevation (< 25 deg: arms down; 25-70: A-pose; 70-115: T-pose; above: arms raised).

**Angles -> segment rotations relative to the thorax** (:func:`segment_rotations`), the inverse of
``analysis.angles``: humerus = YXY(plane, -elevation, rotation) (ISB's elevation is a negative
rotation about X'); forearm = humerus . ZXY(elbow flexion, 0, pronation) (the carrying angle,
which ``angles`` does not export, is 0); hand = forearm . ZXY(wrist flexion, deviation, 0).

**Segment rotations -> bone-local rotations** (:func:`local_rotations`): the bone's target
rotation with the thorax at its rest, ``Q_b = A_t_rest R_s A_s_rest^-1 M_b``, then down the chain
``L_b = M_b^-1 M_p Q_p^-1 Q_b`` (``p`` the parent; a parent that is not driven keeps its rest
pose relative to the thorax). ``L_b`` is the pose bone's local (basis) rotation, so the arm is
posed relative to the rig's chest bone whatever the chest does. The clavicle (optional) takes a
rotation ``D`` about the thorax axes (MyoArm's coupled shoulder girdle): ``Q = A_t D A_t^-1 M``.

**MoBL-ARMS / MyoArm coordinates -> ISB** (:func:`isb_from_mobl`, the relations documented in
``analysis.angles``): plane = elv_angle, elevation = shoulder_elv, axial rotation = shoulder_rot -
elv_angle, elbow flexion = elbow_flexion, pronation = pro_sup + 90 deg, wrist flexion = flexion,
deviation = deviation. The shoulder relations are approximate (the model's axes are a few
degrees off, and its girdle rhythm turns the humerus too: over random poses in the joint
ranges, 1.4 deg median (4.6 max) in elevation and 6.3 deg median (8.3 max) in the humerus's
orientation), so the MyoArm bake takes the shoulder from the model's
own humerus-thorax rotation (:func:`shoulder_angles`), the exact inverse of
``sim.myoarm.targets.shoulder_coordinates``; elbow and wrist keep the relations, as there.

**Back** (:func:`measure`): the ISB angles of posed bones (armature-space rotations, e.g. from
Blender's evaluated pose) through the same rest frames; :func:`long_axis_angle` gives the elbow
flexion from the bones' long axes alone (independent of any frame choice).
"""

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import SynergistError

ISB_DOFS = ("shoulder_plane", "shoulder_elevation", "shoulder_rotation", "elbow_flexion",
            "forearm_pronation", "wrist_flexion", "wrist_deviation")
MOBL_DOFS = ("elv_angle", "shoulder_elv", "shoulder_rot", "elbow_flexion", "pro_sup", "flexion", "deviation")
ARM_SEGMENTS = ("humerus", "forearm", "hand")
SEGMENTS = ("clavicle",) + ARM_SEGMENTS
PRO_SUP_OFFSET_RAD = np.pi / 2
BENT_ELBOW_RAD = np.radians(5.0)

CONVENTION = ("ISB (Wu et al. 2005), relative to the thorax (chest bone): shoulder Y-X-Y (plane, "
              "elevation +, axial rotation internal +), elbow/forearm Z-X-Y (flexion +, pronation +, "
              "0 = palm forward), wrist Z-X-Y (palmar flexion +, ulnar deviation +); from the rig's rest pose")


@dataclass
class BoneRest:
    """One driven bone: its name, rest rotation (3 x 3, armature space), head and tail (m), the
    parent's rest rotation (3 x 3; identity for a root bone) and the parent's segment (None: not driven)."""

    name: str
    rest: np.ndarray
    head: np.ndarray
    tail: np.ndarray
    parent_rest: np.ndarray
    parent_segment: str = None


@dataclass
class RestArm:
    """The rig's arm at rest: bones {segment: BoneRest}, anatomical rest frames {segment or
    "thorax": 3 x 3}, the rest pose's ISB angles (rad), its name, and notes on how it was read."""

    bones: dict
    frames: dict
    rest_angles: dict
    pose_kind: str
    notes: list = field(default_factory=list)
    chest: tuple = None  # (head, tail) of the chest bone at rest (m, armature space), or None
    mirror: np.ndarray = None  # a left arm: the reflection S (3 x 3) it was mirrored by (:func:`mirrored`)

    def describe(self):
        a = {k: np.degrees(v) for k, v in self.rest_angles.items()}
        return (f"{self.pose_kind} (rest: elevation {a['shoulder_elevation']:.0f}, plane "
                f"{a['shoulder_plane']:.0f}, elbow {a['elbow_flexion']:.0f}, pronation "
                f"{a['forearm_pronation']:.0f} deg)")


def _unit(v, what):
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n < 1e-9:
        raise SynergistError(f"rig: {what} has zero length")
    return v / n


def _perp(v, axis):
    """v made perpendicular to the unit ``axis`` (not normalised)."""
    return v - (v @ axis) * axis


def _across(Y, hint, what, direction):
    """The unit vector perpendicular to the unit long axis ``Y`` closest to ``hint``."""
    h = _perp(np.asarray(hint, dtype=float), Y)
    if np.linalg.norm(h) < 1e-6:
        raise SynergistError(f"rig: {what}: the {direction} direction is parallel to the long axis")
    return _unit(h, what)


def frame(y, z_hint, what):
    """Right-handed frame (columns X Y Z) with Y along ``y`` and Z as close to ``z_hint`` as allowed."""
    Y = _unit(y, what)
    Z = _across(Y, z_hint, what, "lateral")
    return np.column_stack([np.cross(Y, Z), Y, Z])


def frame_xy(y, x_hint, what):
    """Right-handed frame with Y along ``y`` and X as close to ``x_hint`` as allowed."""
    Y = _unit(y, what)
    X = _across(Y, x_hint, what, "forward")
    return np.column_stack([X, Y, np.cross(X, Y)])


def classify_rest(elevation_rad):
    """Name of the rest pose from the upper arm's elevation (rad) relative to the thorax."""
    e = np.degrees(elevation_rad)
    if e < 25:
        return "arms down"
    if e < 70:
        return "A-pose"
    if e <= 115:
        return "T-pose"
    return "arms raised"


def rest_arm(bones, chest=None, knuckles=None, up=(0.0, 0.0, 1.0), chest_rest=None):
    """:class:`RestArm` from the rig's rest geometry (armature space).

    ``bones``: {segment: BoneRest} with "humerus", "forearm", "hand" (and optionally "clavicle");
    ``chest``: (head, tail) of the chest bone, or None (the armature's ``up`` and origin);
    ``knuckles``: (index head, little-finger head) of the hand, or None; ``chest_rest``: the
    chest bone's rest rotation (3 x 3), kept for :func:`measure` with a posed chest.
    """
    for seg in ARM_SEGMENTS:
        if seg not in bones:
            raise SynergistError(f"rig: no {seg} bone")
    notes = []
    hum, fore, hand = (bones[s] for s in ARM_SEGMENTS)
    if chest is not None:
        head, tail = (np.asarray(x, dtype=float) for x in chest)
        y_t = _unit(tail - head, "the chest bone")
        right = _perp(hum.head - head, y_t)
        notes.append("thorax from the chest bone")
    else:
        y_t = _unit(up, "the armature's up axis")
        right = _perp(hum.head, y_t)
        notes.append("no chest bone: thorax = the armature's axes (+Z up, right towards the upper arm)")
    A_t = frame(y_t, right, "thorax (chest bone -> upper arm)")
    fwd = A_t[:, 0]
    y_h = hum.head - hum.tail
    y_f = fore.head - fore.tail
    bend = np.arccos(np.clip(_unit(y_h, "upper arm") @ _unit(y_f, "forearm"), -1.0, 1.0))
    if bend > BENT_ELBOW_RAD:
        A_h = frame(y_h, np.cross(_unit(y_h, "upper arm"), _unit(y_f, "forearm")), "humerus")
        notes.append(f"humerus axial rotation from the rest elbow bend ({np.degrees(bend):.0f} deg)")
    else:
        A_h = frame_xy(y_h, fwd if abs(_unit(y_h, "upper arm") @ fwd) < 0.95 else -A_t[:, 1], "humerus")
        notes.append("humerus: no axial rotation at rest (elbow straight)")
    if knuckles is not None:
        radial = np.asarray(knuckles[0], dtype=float) - np.asarray(knuckles[1], dtype=float)
        notes.append("forearm/hand: radial direction from the index and little-finger knuckles")
    else:
        radial = fwd
        notes.append("forearm/hand: no finger bones, thumb assumed forward (palms down in a T/A-pose, in with the arms down)")
    A_f = frame(y_f, radial, "forearm")
    A_hand = frame(hand.head - hand.tail, radial, "hand")
    frames = {"thorax": A_t, "humerus": A_h, "forearm": A_f, "hand": A_hand}
    frames["thorax_bone"] = np.eye(3) if chest_rest is None else np.asarray(chest_rest, dtype=float)
    if "clavicle" in bones:
        frames["clavicle"] = A_t.copy()  # the clavicle turns about the thorax axes
    rest_angles = angles_from_frames({k: v[None] for k, v in frames.items()})
    rest_angles = {k: float(v[0]) for k, v in rest_angles.items()}
    kind = classify_rest(rest_angles["shoulder_elevation"])
    return RestArm(dict(bones), frames, rest_angles, kind, notes, chest)


# ---------------------------------------------------------------- angles <-> frames

def _euler(seq, angles):
    return Rotation.from_euler(seq, np.asarray(angles, dtype=float)).as_matrix()


def fill_gaps(angles, dofs=ISB_DOFS):
    """Angles with NaN samples interpolated linearly (constant at the ends); returns (filled
    dict, number of filled samples). A DoF without two finite samples is an error."""
    out, filled = {}, 0
    for d in dofs:
        if d not in angles:
            raise SynergistError(f"rig: no {d} angle")
        a = np.asarray(angles[d], dtype=float)
        ok = np.isfinite(a)
        if ok.sum() < 2:
            raise SynergistError(f"rig: the {d} angle has fewer than two defined samples")
        if not ok.all():
            t = np.arange(a.size)
            a = a.copy()
            a[~ok] = np.interp(t[~ok], t[ok], a[ok])
            filled += int((~ok).sum())
        out[d] = a
    return out, filled


def segment_rotations(angles):
    """{segment: T x 3 x 3} rotations of the humerus, forearm and hand relative to the thorax
    (in thorax-anatomical coordinates) from ISB ``angles`` {dof: (T,) rad} (module doc)."""
    a = {d: np.atleast_1d(np.asarray(angles[d], dtype=float)) for d in ISB_DOFS}
    zero = np.zeros_like(a["elbow_flexion"])
    R_h = _euler("YXY", np.column_stack([a["shoulder_plane"], -a["shoulder_elevation"], a["shoulder_rotation"]]))
    R_e = _euler("ZXY", np.column_stack([a["elbow_flexion"], zero, a["forearm_pronation"]]))
    R_w = _euler("ZXY", np.column_stack([a["wrist_flexion"], a["wrist_deviation"], zero]))
    R_f = R_h @ R_e
    return {"humerus": R_h, "forearm": R_f, "hand": R_f @ R_w}


def _rel(R_a, R_b):
    return np.einsum("tji,tjk->tik", R_a, R_b)


def _continuous(x):
    out = np.unwrap(np.asarray(x, dtype=float))
    return out - 2 * np.pi * np.round(np.median(out) / (2 * np.pi))


def angles_from_frames(frames):
    """ISB angles {dof: (T,) rad} of anatomical frames {"thorax", "humerus", "forearm", "hand":
    T x 3 x 3} (the sequences of ``analysis.angles``; elevation positive)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gimbal lock at elevation 0: angles stay valid
        yxy = Rotation.from_matrix(_rel(frames["thorax"], frames["humerus"])).as_euler("YXY")
        elbow = Rotation.from_matrix(_rel(frames["humerus"], frames["forearm"])).as_euler("ZXY")
        wrist = Rotation.from_matrix(_rel(frames["forearm"], frames["hand"])).as_euler("ZXY")
    return {"shoulder_plane": _continuous(yxy[:, 0] - np.pi), "shoulder_elevation": yxy[:, 1],
            "shoulder_rotation": _continuous(yxy[:, 2] - np.pi), "elbow_flexion": _continuous(elbow[:, 0]),
            "forearm_pronation": _continuous(elbow[:, 2]), "wrist_flexion": _continuous(wrist[:, 0]),
            "wrist_deviation": wrist[:, 1]}


def shoulder_angles(R_th):
    """ISB shoulder angles {plane, elevation, rotation: (T,) rad} of humerus-thorax rotations
    ``R_th`` (T x 3 x 3, humerus axes in thorax-anatomical coordinates; e.g. MyoArm's
    torso^T humerus body rotation, whose body frames follow the ISB axes)."""
    return shoulder_angles_of_euler(shoulder_euler(R_th))


def shoulder_euler(R_th):
    """The raw YXY Euler angles (T x 3 rad, scipy's branch) of humerus-thorax rotations, frame
    by frame (a live update converts only the frames its rollout changed)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gimbal lock at elevation 0: angles stay valid
        return Rotation.from_matrix(np.asarray(R_th, dtype=float)).as_euler("YXY")  # as angles_from_frames


def shoulder_angles_of_euler(yxy):
    """:func:`shoulder_angles` from :func:`shoulder_euler`'s raw angles (T x 3): plane and
    rotation continuous over the clip."""
    return {"shoulder_plane": _continuous(yxy[:, 0] - np.pi), "shoulder_elevation": yxy[:, 1],
            "shoulder_rotation": _continuous(yxy[:, 2] - np.pi)}


def isb_from_mobl(q):
    """ISB angles {dof: (T,) rad} from MoBL-ARMS / MyoArm coordinates ``q`` (T x 7, :data:`MOBL_DOFS` order)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.shape[1] != len(MOBL_DOFS):
        raise SynergistError(f"rig: MoBL coordinates of shape {q.shape} are not T x {len(MOBL_DOFS)}")
    c = dict(zip(MOBL_DOFS, q.T))
    return {"shoulder_plane": c["elv_angle"], "shoulder_elevation": c["shoulder_elv"],
            "shoulder_rotation": c["shoulder_rot"] - c["elv_angle"], "elbow_flexion": c["elbow_flexion"],
            "forearm_pronation": c["pro_sup"] + PRO_SUP_OFFSET_RAD, "wrist_flexion": c["flexion"],
            "wrist_deviation": c["deviation"]}


def mobl_from_isb(angles):
    """The inverse of :func:`isb_from_mobl`: T x 7 MoBL coordinates from ISB angles."""
    a = {d: np.atleast_1d(np.asarray(angles[d], dtype=float)) for d in ISB_DOFS}
    return np.column_stack([a["shoulder_plane"], a["shoulder_elevation"], a["shoulder_rotation"] + a["shoulder_plane"],
                            a["elbow_flexion"], a["forearm_pronation"] - PRO_SUP_OFFSET_RAD,
                            a["wrist_flexion"], a["wrist_deviation"]])


# ---------------------------------------------------------------- bone-local rotations

def local_rotations(rest, angles, clavicle=None):
    """{segment: T x 3 x 3} pose-bone local (basis) rotations putting the rig's arm at ISB
    ``angles`` {dof: (T,) rad} relative to its chest bone. ``clavicle``: T x 3 x 3 rotations
    of the clavicle about the thorax axes (thorax-anatomical coordinates) relative to its rest,
    or None (the clavicle bone, if any, stays at rest)."""
    rel = segment_rotations(angles)
    T = rel["humerus"].shape[0]
    A_t = rest.frames["thorax"]
    Q = {}
    if "clavicle" in rest.bones:
        D = np.broadcast_to(np.eye(3), (T, 3, 3)) if clavicle is None else np.asarray(clavicle, dtype=float)
        if D.shape != (T, 3, 3):
            raise SynergistError(f"rig: clavicle rotations of shape {D.shape} for {T} frames")
        Q["clavicle"] = A_t @ D @ A_t.T @ rest.bones["clavicle"].rest
    for seg in ARM_SEGMENTS:
        Q[seg] = A_t @ rel[seg] @ rest.frames[seg].T @ rest.bones[seg].rest
    out = {}
    for seg in (s for s in SEGMENTS if s in Q):
        b = rest.bones[seg]
        Qp = Q[b.parent_segment] if b.parent_segment in Q else np.broadcast_to(b.parent_rest, (T, 3, 3))
        out[seg] = b.rest.T @ b.parent_rest @ np.swapaxes(Qp, 1, 2) @ Q[seg]
    return out


def posed(rest, local):
    """Armature-space rotations {segment: T x 3 x 3} of the driven bones from their local
    rotations (the thorax at rest): the forward chain of :func:`local_rotations`."""
    P = {}
    T = next(iter(local.values())).shape[0]
    for seg in (s for s in SEGMENTS if s in local):
        b = rest.bones[seg]
        Pp = P[b.parent_segment] if b.parent_segment in P else np.broadcast_to(b.parent_rest, (T, 3, 3))
        P[seg] = Pp @ b.parent_rest.T @ b.rest @ local[seg]
    return P


def measure(rest, pose, thorax_pose=None):
    """ISB angles {dof: (T,) rad} of posed bones: ``pose`` {segment: T x 3 x 3 armature-space
    rotations of the humerus, forearm and hand bones}; ``thorax_pose``: T x 3 x 3 rotations of
    the chest bone (None: at rest); ``rest`` the :class:`RestArm` of the rig."""
    T = pose["humerus"].shape[0]
    A = {}
    for seg in ARM_SEGMENTS:
        A[seg] = np.asarray(pose[seg], dtype=float) @ rest.bones[seg].rest.T @ rest.frames[seg]
    if thorax_pose is None:
        A["thorax"] = np.broadcast_to(rest.frames["thorax"], (T, 3, 3))
    else:
        M_c = rest.frames["thorax_bone"]
        A["thorax"] = np.asarray(thorax_pose, dtype=float) @ M_c.T @ rest.frames["thorax"]
    return angles_from_frames(A)


def long_axis_angle(dir_a, dir_b):
    """Angle (T,) rad between two bones' long axes (T x 3 each): the elbow flexion from the
    upper-arm and forearm directions, whatever frames one picks."""
    a = np.asarray(dir_a, dtype=float)
    b = np.asarray(dir_b, dtype=float)
    c = np.einsum("ti,ti->t", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.arccos(np.clip(c, -1.0, 1.0))


def hemisphere_continuous(q):
    """Quaternions (T x 4) with each row's sign chosen so that consecutive rows have a dot
    product >= 0 (the same rotations; the first row kept): row t flips when the product of
    the raw dot signs up to t is negative (a loop flipping row by row, in one pass)."""
    q = np.array(q, dtype=float)
    if len(q) > 1:
        d = np.einsum("ij,ij->i", q[1:], q[:-1])
        q[1:] *= np.cumprod(np.where(d < 0, -1.0, 1.0))[:, None]
    return q


def quaternions(R):
    """Unit quaternions (T x 4, w x y z, hemisphere continuous over T) of rotations R (T x 3 x 3).
    (scipy orthogonalises each matrix first: a rig's float32 rest matrices are not exactly
    orthonormal. Skipping that, ``assume_valid``, moved the baked values by 1e-7, enough to
    send From Motion's MyoArm refinement elsewhere on bpy 4.2-5.2.)"""
    return quaternions_of_many([R])[0]


def quaternions_of_many(Rs):
    """:func:`quaternions` of each of the rotation sequences ``Rs`` (a list of T_i x 3 x 3), converted
    in one scipy call (each matrix on its own: the same quaternions bit for bit) and made hemisphere
    continuous sequence by sequence."""
    Rs = [np.asarray(R, dtype=float).reshape(-1, 3, 3) for R in Rs]
    n = np.cumsum([0] + [len(R) for R in Rs])
    if n[-1] == 0:
        return [np.empty((0, 4)) for _ in Rs]
    q = Rotation.from_matrix(np.concatenate(Rs)).as_quat()[:, [3, 0, 1, 2]]
    return [hemisphere_continuous(q[a:b]) for a, b in zip(n[:-1], n[1:])]


# ---------------------------------------------------------------- left arms

FLIP_X = np.diag([-1.0, 1.0, 1.0])


def mirrored(bones, chest=None, knuckles=None, chest_rest=None, up=(0.0, 0.0, 1.0)):
    """A left arm as the right arm it mirrors (ISB angles of a left arm are those of its mirror
    image, as ``analysis.angles`` reads them): positions reflected through the thorax's mid-sagittal
    plane (through the chest bone's head, normal to the chest axis and the lateral direction of
    the upper arm), rest rotations M -> S M F (F flips the bone's X: proper again, Y still along
    the bone). Returns a :class:`RestArm` whose ``mirror`` is S; :func:`unmirror_local` and
    :func:`mirror_pose` translate its rotations to and from the real left bones."""
    hum = bones["humerus"]
    if chest is not None:
        c = np.asarray(chest[0], dtype=float)
        axis = _unit(np.asarray(chest[1], dtype=float) - c, "the chest bone")
    else:
        c, axis = np.zeros(3), _unit(up, "the armature's up axis")
    n = _unit(_perp(hum.head - c, axis), "the left upper arm's lateral offset")
    S = np.eye(3) - 2.0 * np.outer(n, n)

    def P(p):
        return None if p is None else c + S @ (np.asarray(p, dtype=float) - c)

    def R(M):
        return S @ np.asarray(M, dtype=float) @ FLIP_X

    mb = {seg: BoneRest(b.name, R(b.rest), P(b.head), P(b.tail),
                        R(b.parent_rest) if b.parent_segment else np.eye(3), b.parent_segment)
          for seg, b in bones.items()}
    rest = rest_arm(mb, chest=None if chest is None else (P(chest[0]), P(chest[1])),
                    knuckles=None if knuckles is None else (P(knuckles[0]), P(knuckles[1])),
                    up=up, chest_rest=None if chest_rest is None else R(chest_rest))
    rest.mirror = S
    rest.notes.append("left arm: posed as the mirror image of a right arm")
    return rest


def unmirror_local(rest, local):
    """Local rotations of the real (left) bones from those of their mirror image: F L F."""
    if rest.mirror is None:
        return local
    return {k: FLIP_X @ v @ FLIP_X for k, v in local.items()}


def mirror_pose(rest, R):
    """Armature-space rotations (T x 3 x 3) of real left bones as their mirror image's: S R F."""
    if rest.mirror is None or R is None:
        return R
    return rest.mirror @ np.asarray(R, dtype=float) @ FLIP_X

