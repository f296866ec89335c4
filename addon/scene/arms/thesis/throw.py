"""Throw to Target on the thesis arm (addon/scene/throw.py looks this room up): the arm built
from the rig's rest geometry in world space, and the rig's hand in the scene (:class:`RigHand`):
the mapped chain as the target Action poses it at the release frame and the frames either side
(trunk, other bones, the swing off each hinge, the rig object's transform), posed by the arm's
hinge angles as Simulate bakes them, so the goals are measured on the hand the animator sees."""

import numpy as np


def hand_bone(sim):
    """The hand bone of the simulation inputs ``sim`` (the wrist's mapped bone)."""
    return sim.bones[2]


def throw_arm(sim, W, threads, hand=None):
    """(the ``sim.direct.Throw`` of the scene's arm: its model, q0, qd0; W (6 x N) in the arm's
    muscle rows; the shift scene - model world, zero: the arm is built in the scene's world) for
    ``sim.direct.direct`` (bpy-free). ``hand``: a :class:`RigHand` (:func:`scene_hand`): the goals
    are then measured on the rig's hand in the scene, posed by the arm's hinge angles."""
    from . import simulate as thesis_sim
    from .....sim import direct
    from .....sim.thesis import simulate as S
    from .....sim.thesis.arm import ThesisArm

    arm = ThesisArm(thesis_sim.model_for(sim.desc), sim.desc)
    release = None
    if hand is not None:  # the hinges only (no trunk joints): qvel columns follow qpos's by nq
        qcols = S.model_info(arm.model)["qadr"]
        release = hand.with_columns(qcols, qcols + arm.model.nq)
    return direct.Throw(arm, sim.rate_hz, q0=sim.q0, qd0=sim.qd0, threads=threads, release_hand=release), W, \
        np.zeros(3)


# --- the rig's hand in the scene (issue 18 item 4) ------------------------------------------------

def _quat_matrix(q):
    """3 x 3 rotation of the unit quaternion ``q`` (w x y z)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


class RigHand:
    """The rig's hand in the scene as a function of the three hinge angles (bpy-free): the bake's
    convention (``armature.bake_angles``: pose = swing(target) * twist(axis, q)) on the mapped
    chain, everything else of the target Action as evaluated at the scene ``frames`` (K
    consecutive frames around the release, the middle one the release).

    ``pre`` (K x 3 x 4 x 4): the bone's world matrix without its own rotation and scale
    (the world matrix of the bone before it in the chain factored out; the first: in the world);
    ``scale`` (K x 3 x 4 x 4) the bones' basis scale; ``swing`` (K x 3 x 4) the target's swing
    quaternions; ``axes`` (3 x 3) bone-local hinge axes; ``length`` the hand bone's length
    (armature units); ``fps`` the scene rate (frames/s); ``turn`` (4 x 4) a world turn applied
    after (the heading turn of ``throw.compute``); ``qcols`` / ``vcols`` the hinge angles' and
    velocities' columns in the arm's states."""

    def __init__(self, frames, pre, scale, swing, axes, length, fps, qcols=None, vcols=None):
        self.frames = np.asarray(frames, dtype=float)
        self.pre, self.scale, self.swing = np.asarray(pre), np.asarray(scale), np.asarray(swing)
        self.axes = np.asarray(axes, dtype=float)
        self.length, self.fps = float(length), float(fps)
        self.qcols, self.vcols = qcols, vcols
        self.turn = np.eye(4)
        self.mid = len(self.frames) // 2

    def with_columns(self, qcols, vcols):
        out = RigHand(self.frames, self.pre, self.scale, self.swing, self.axes, self.length, self.fps, qcols, vcols)
        out.turn = self.turn.copy()
        return out

    def point(self, q, k):
        """World point (3,) m of the hand bone's tail for hinge angles ``q`` (3,) rad at frame index ``k``."""
        M = self.turn.copy()
        for j in range(3):
            a = self.axes[j] / np.linalg.norm(self.axes[j])
            s, c = np.sin(0.5 * q[j]), np.cos(0.5 * q[j])
            sw = self.swing[k, j]
            tw = np.r_[c, s * a]
            quat = np.r_[sw[0] * tw[0] - sw[1:] @ tw[1:], sw[0] * tw[1:] + tw[0] * sw[1:] + np.cross(sw[1:], tw[1:])]
            R = np.eye(4)
            R[:3, :3] = _quat_matrix(quat)
            M = M @ self.pre[k, j] @ R @ self.scale[k, j]
        return (M @ np.array([0.0, self.length, 0.0, 1.0]))[:3]

    def shoulder_unturned(self, k=None):
        """World point (3,) m of the first bone's head at frame index ``k`` (default: the release),
        without :attr:`turn`."""
        return self.pre[self.mid if k is None else k, 0][:3, 3].copy()

    def shoulder(self, k=None):
        """World point (3,) m of the first bone's head at frame index ``k`` (default: the release)."""
        k = self.mid if k is None else k
        return (self.turn @ self.pre[k, 0])[:3, 3]

    def release(self, q, qd, h=1e-6):
        """(p, v) at the release frame for angles ``q`` rad and velocities ``qd`` rad/s: the hinge
        part of the velocity by the chain's Jacobian, the rest (trunk, swing) by differences of the
        gathered frames."""
        m = self.mid
        p = self.point(q, m)
        J = np.column_stack([(self.point(q + h * e, m) - p) / h for e in np.eye(3)])
        dt = 2.0 / self.fps
        moving = (self.point(q, m + 1) - self.point(q, m - 1)) / dt
        return p, J @ np.asarray(qd, dtype=float) + moving

    def __call__(self, states):
        """``sim.direct.Throw``'s ``release_hand``: (B x 3, B x 3) for release states (B x nstate)."""
        states = np.atleast_2d(states)
        out = [self.release(st[self.qcols], st[self.vcols]) for st in states]
        return np.array([o[0] for o in out]), np.array([o[1] for o in out])

    def exact(self, q_frames):
        """(p, v) at the release as the baked rig shows it: the hand at the release frame and its
        velocity by central differences of the frames before and after, for hinge angles
        ``q_frames`` (K x 3) rad at the gathered frames."""
        m = self.mid
        p = self.point(q_frames[m], m)
        v = (self.point(q_frames[m + 1], m + 1) - self.point(q_frames[m - 1], m - 1)) * (self.fps / 2.0)
        return p, v


def chain_sample(sim):
    """``fn(evaluated rig) -> (worlds, bases)``: the mapped bones' world matrices (3 x 4 x 4, the
    rig's world matrix times the pose matrix) and pose bases (3 x 4 x 4) of one evaluated frame
    (``throw.sample_rig`` calls it at each gathered frame, main thread)."""

    def fn(ev):
        mw = np.array(ev.matrix_world, dtype=float)
        return ([mw @ np.array(ev.pose.bones[b].matrix, dtype=float) for b in sim.bones],
                [np.array(ev.pose.bones[b].matrix_basis, dtype=float) for b in sim.bones])

    return fn


def scene_hand(sim, frames, samples, hand_length, fps):
    """The :class:`RigHand` of the rig of ``sim`` at scene ``frames`` from :func:`chain_sample`'s
    ``samples`` (one per frame), the hand bone's length (armature units), the scene rate."""
    from ... import armature

    pre, scale, swing = [], [], []
    for worlds, bases in samples:
        prev = np.eye(4)
        row_pre, row_s, row_sw = [], [], []
        for j, (world, basis) in enumerate(zip(worlds, bases)):
            sc = np.linalg.norm(basis[:3, :3], axis=0)
            rs = np.eye(4)
            rs[:3, :3] = basis[:3, :3]
            row_pre.append(np.linalg.inv(prev) @ world @ np.linalg.inv(rs))
            row_s.append(np.diag(np.r_[sc, 1.0]))
            row_sw.append(armature.swing_quats(_matrix_quat(basis[:3, :3] / sc[None, :])[None], sim.axes[j])[0])
            prev = world
        pre.append(row_pre)
        scale.append(row_s)
        swing.append(row_sw)
    return RigHand(frames, pre, scale, swing, [armature.axis_vector(a) for a in sim.axes], hand_length, fps)


def _matrix_quat(R):
    """Unit quaternion (w x y z) of the rotation matrix ``R`` (3 x 3)."""
    import mathutils

    return np.array(mathutils.Matrix(np.asarray(R).tolist()).to_quaternion(), dtype=float)
