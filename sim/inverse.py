"""Inverse dynamics of a recorded motion on a MuJoCo arm (bpy-free).

The joint angles of a clip (rad, sampled at ``rate_hz``) are smoothed (optional zero-phase
Butterworth low-pass, ``scipy.signal``), interpolated by a cubic spline
(``scipy.interpolate.CubicSpline``) and differentiated analytically for the rates (rad/s)
and accelerations (rad/s^2). ``mujoco.mj_inverse`` then gives, frame by frame, the
generalised force (N m per hinge) that must act on each joint: ``qfrc_inverse`` = M(q) qdd +
bias(q, qd) - passive(q, qd) (joint damping included; muscle passive force is part of the
actuator force and is handled by ``sim/static_opt.py``). Joints not driven by muscles (a
trunk or shoulder abduction "following the recording", the kinematic DoFs) are set to their
recorded trajectories, so their motion's inertial effect on the arm is in the torques.

Works for any model whose joints are hinges or slides named in ``joints`` (the thesis arm's
``shoulder``, ``elbow``, ``wrist`` by default, or MyoArm's).
"""

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy import signal
from scipy.interpolate import CubicSpline

from ..errors import SynergistError
from .thesis.description import DOFS


@dataclass
class InverseResult:
    """Inverse dynamics of a clip. Angles rad, rates rad/s, accelerations rad/s^2, torques N m.

    ``joints`` the muscle-driven joints (columns of q, qd, qdd, tau); ``kinematic`` the other
    joints set from the recording ({name: (q, qd, qdd) each (T,)}); ``t`` (T,) s.
    """

    joints: list
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    rate_hz: float
    kinematic: dict
    cutoff_hz: float = None


def joint_addresses(model, joints):
    """(qpos addresses, dof addresses) int arrays of the hinge/slide ``joints`` of ``model``."""
    qadr, vadr = [], []
    for name in joints:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            raise SynergistError(f"inverse dynamics: the model has no joint {name!r}")
        if int(model.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            raise SynergistError(f"inverse dynamics: joint {name!r} is not a hinge or slide")
        qadr.append(int(model.jnt_qposadr[j]))
        vadr.append(int(model.jnt_dofadr[j]))
    return np.array(qadr, dtype=int), np.array(vadr, dtype=int)


def derivatives(q, rate_hz, cutoff_hz=None, order=4):
    """Smoothed angles, rates and accelerations of ``q`` (T x n or T,) sampled at ``rate_hz``.

    ``cutoff_hz`` None: no filtering; else a zero-phase Butterworth low-pass of ``order``
    (``scipy.signal.sosfiltfilt``). Returns (q, qd, qdd) with the shape of ``q``, in the unit
    of ``q`` per s and s^2.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim not in (1, 2) or q.shape[0] < 4 or not np.all(np.isfinite(q)):
        raise SynergistError(f"inverse dynamics: angles of shape {q.shape} must be T x n finite values, T >= 4")
    if not (isinstance(rate_hz, (int, float)) and np.isfinite(rate_hz) and rate_hz > 0):
        raise SynergistError(f"inverse dynamics: rate_hz = {rate_hz!r} must be a positive number")
    if cutoff_hz is not None:
        if not 0 < cutoff_hz < 0.5 * rate_hz:
            raise SynergistError(f"inverse dynamics: cutoff {cutoff_hz!r} Hz is not below the "
                                 f"{0.5 * rate_hz:g} Hz Nyquist frequency")
        sos = signal.butter(order, cutoff_hz, fs=rate_hz, output="sos")
        q = signal.sosfiltfilt(sos, q, axis=0)
    t = np.arange(q.shape[0]) / float(rate_hz)
    spline = CubicSpline(t, q, axis=0)
    return spline(t), spline(t, 1), spline(t, 2)


def inverse_dynamics(model, q, rate_hz=100.0, joints=DOFS, kinematic=None, cutoff_hz=None):
    """Joint torques (T x len(joints), N m) that reproduce the recorded motion.

    ``q`` (T x len(joints)) rad, or {joint: (T,)}; ``rate_hz`` (Hz) its sample rate;
    ``kinematic`` {joint: (T,) rad} other joints following the recording (the trunk); every
    other joint stays at the model's ``qpos0``; ``cutoff_hz`` optional low-pass (see
    :func:`derivatives`). Returns an :class:`InverseResult`.
    """
    joints = list(joints)
    if isinstance(q, dict):
        missing = [j for j in joints if j not in q]
        if missing:
            raise SynergistError(f"inverse dynamics: no angles for joint(s) {', '.join(missing)}")
        q = np.stack([np.asarray(q[j], dtype=float) for j in joints], axis=1)
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != len(joints):
        raise SynergistError(f"inverse dynamics: angles of shape {q.shape} are not T x {len(joints)} "
                             f"({', '.join(joints)})")
    kinematic = dict(kinematic or {})
    clash = set(kinematic) & set(joints)
    if clash:
        raise SynergistError(f"inverse dynamics: joint(s) {', '.join(sorted(clash))} are both muscle-driven and kinematic")
    qadr, vadr = joint_addresses(model, joints)
    kin_names = list(kinematic)
    kadr, kvadr = joint_addresses(model, kin_names)
    qs, qd, qdd = derivatives(q, rate_hz, cutoff_hz)
    T = q.shape[0]
    kin = {}
    for name in kin_names:
        traj = np.asarray(kinematic[name], dtype=float)
        if traj.shape != (T,):
            raise SynergistError(f"inverse dynamics: kinematic joint {name!r} has shape {traj.shape}, not ({T},)")
        kin[name] = derivatives(traj, rate_hz, cutoff_hz)
    data = mujoco.MjData(model)
    tau = np.empty((T, len(joints)))
    for k in range(T):
        data.qpos[:] = model.qpos0
        data.qvel[:] = 0.0
        data.qacc[:] = 0.0
        data.qpos[qadr], data.qvel[vadr], data.qacc[vadr] = qs[k], qd[k], qdd[k]
        for name, a, v in zip(kin_names, kadr, kvadr):
            data.qpos[a], data.qvel[v], data.qacc[v] = kin[name][0][k], kin[name][1][k], kin[name][2][k]
        mujoco.mj_inverse(model, data)
        tau[k] = data.qfrc_inverse[vadr]
    if not np.all(np.isfinite(tau)):
        raise SynergistError("inverse dynamics: MuJoCo returned non-finite torques (check the angles)")
    return InverseResult(joints=joints, t=np.arange(T) / float(rate_hz), q=qs, qd=qd, qdd=qdd, tau=tau,
                         rate_hz=float(rate_hz), kinematic=kin, cutoff_hz=cutoff_hz)
