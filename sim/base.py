"""The moving trunk shared by both arm models: a prescribed base from the recorded thorax (bpy-free).

A model's trunk body carries six base joints (:data:`BASE_DOFS`: slides along the world x,
y, z axes, then hinges about the body's z, x, y axes, an intrinsic Z-X-Y Euler sequence)
pivoting at the sternal notch (IJ). Each joint has a huge armature A = :data:`BASE_ARMATURE`
and one general actuator of force A (u - w^2 q - 2 w qdot) (w = :data:`BASE_OMEGA`):
with the control u = qacc* + w^2 q* + 2 w qdot* the base's acceleration is the prescribed
qacc* plus a critically damped correction of drift, whatever the arm does (A dwarfs the
arm's reaction), while the arm keeps its coupling to the base acceleration in the mass
matrix: gravity and the trunk's linear and angular accelerations act on the arm. (A mocap
body would move the arm without giving it the base's acceleration.) :func:`add_base`
builds the joints and actuators on an ``mujoco.MjSpec`` body (sim/thesis/model.py for the thesis
arm, sim/myoarm/spec.py for MyoArm).

The trajectory (:class:`BaseTrajectory`): translation = recorded IJ - model IJ at rest (m),
rotation R(t) = R_thorax(t) R_thorax0^T (R_thorax: columns the ISB thorax axes X anterior,
Y superior, Z right in the lab frame, z up; R_thorax0 the model's at rest, which differs
between the models), decomposed as intrinsic Z-X-Y Euler angles
(``scipy.spatial.transform.Rotation``), unwrapped over time. A cubic spline through the
(optionally zero-phase low-pass filtered) samples gives the base's qpos, qvel and qacc at
every physics step.
"""

from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import SynergistError

BASE_DOFS = ("base_tx", "base_ty", "base_tz", "base_rz", "base_rx", "base_ry")
BASE_AXES = {"base_tx": (1, 0, 0), "base_ty": (0, 1, 0), "base_tz": (0, 0, 1),
             "base_rz": (0, 0, 1), "base_rx": (1, 0, 0), "base_ry": (0, 1, 0)}
BASE_ARMATURE = 1.0e5   # kg (slides) / kg m^2 (hinges)
BASE_OMEGA = 60.0       # rad/s, drift correction of the prescribed base


@dataclass
class BaseTrajectory:
    """Base joint trajectory at the samples: qpos/qvel/qacc (T x 6) in m, rad, /s, /s^2."""

    rate_hz: float
    qpos: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray

    @property
    def n_frames(self):
        return self.qpos.shape[0]

    def spline(self):
        from scipy.interpolate import CubicSpline

        return CubicSpline(np.arange(self.n_frames) / self.rate_hz, self.qpos, axis=0)

    def controls(self, n_sub, timestep_s):
        """Base actuator controls ((T-1) n_sub x 6) for the physics steps, each evaluated at
        its step's start time. The last result is kept (live updates roll the same trunk out
        again and again) while ``qpos`` holds the same values; callers get a copy."""
        memo = self.__dict__.get("_controls")
        if memo is not None and memo[0] == (n_sub, timestep_s) and np.array_equal(memo[1], self.qpos):
            return memo[2].copy()
        s = self.spline()
        t = np.arange((self.n_frames - 1) * n_sub) * timestep_s
        w = BASE_OMEGA
        out = s(t, 2) + w * w * s(t) + 2.0 * w * s(t, 1)
        self.__dict__["_controls"] = ((n_sub, timestep_s), self.qpos.copy(), out)
        return out.copy()

    def head(self, n_frames):
        """The first ``n_frames`` samples (a new trajectory)."""
        n = int(n_frames)
        return BaseTrajectory(self.rate_hz, self.qpos[:n], self.qvel[:n], self.qacc[:n])

    def check(self, n_frames, rate_hz, who="simulation"):
        """Refuse a trajectory that is not ``n_frames`` finite samples at ``rate_hz``."""
        ok = all(np.shape(a) == (self.n_frames, len(BASE_DOFS)) for a in (self.qpos, self.qvel, self.qacc))
        if not ok or not all(np.all(np.isfinite(a)) for a in (self.qpos, self.qvel, self.qacc)):
            raise SynergistError(f"{who}: the trunk trajectory's qpos/qvel/qacc must be finite T x 6 arrays")
        if self.n_frames != n_frames or abs(self.rate_hz - rate_hz) > 1e-9:
            raise SynergistError(f"{who}: the trunk trajectory has {self.n_frames} frames at {self.rate_hz:g} Hz, "
                                 f"the excitations {n_frames} at {rate_hz:g} Hz")
        return self

    def moves(self):
        """True unless every sample sits at the first pose."""
        return bool(np.any(self.qpos != self.qpos[0]) or np.any(self.qvel != 0))


def add_base(spec, body, actuators=True):
    """Put the six base joints on ``body`` (an ``MjSpec`` body, pivot at its origin unless
    moved on the compiled model, ``jnt_pos``) and, with ``actuators``, one base actuator per
    joint on ``spec`` (else call :func:`add_base_actuators` later, e.g. after the muscles)."""
    for name in BASE_DOFS:
        kind = mujoco.mjtJoint.mjJNT_SLIDE if name[5] == "t" else mujoco.mjtJoint.mjJNT_HINGE
        spec_j = body.add_joint(name=name, type=kind, axis=BASE_AXES[name])
        spec_j.armature = BASE_ARMATURE
        spec_j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    if actuators:
        add_base_actuators(spec)


def add_base_actuators(spec):
    """One general actuator ``base_<dof>`` per base joint: force A (u - w^2 q - 2 w qdot)."""
    for name in BASE_DOFS:
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        gain = np.zeros(10)
        gain[0] = BASE_ARMATURE
        bias = np.zeros(10)
        bias[1] = -BASE_ARMATURE * BASE_OMEGA ** 2
        bias[2] = -2.0 * BASE_ARMATURE * BASE_OMEGA
        act.gainprm = gain
        act.biasprm = bias
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE


def _lowpass(x, rate_hz, cutoff_hz):
    if cutoff_hz is None:
        return x
    from scipy.signal import butter, sosfiltfilt

    if not 0 < cutoff_hz < 0.5 * rate_hz:
        raise SynergistError(f"trunk: cutoff {cutoff_hz!r} Hz must lie in (0, {0.5 * rate_hz:g}) Hz")
    if x.shape[0] < 16:
        return x
    sos = butter(2, cutoff_hz, fs=rate_hz, output="sos")
    return sosfiltfilt(sos, x, axis=0, padlen=min(3 * 4, x.shape[0] - 1))


def from_thorax(origin_m, axes, rate_hz, model_ij_m, axes0, cutoff_hz=10.0, ground_origin=True):
    """:class:`BaseTrajectory` from the recorded thorax: ``origin_m`` (T x 3) IJ in the lab (m,
    z up), ``axes`` (T x 3 x 3) rotation matrices whose columns are the ISB thorax axes in
    the lab; ``model_ij_m`` (3,) the model's IJ at rest and ``axes0`` (3 x 3) its thorax
    axes at rest (columns, world). With ``ground_origin`` the horizontal lab position is
    moved so that the base starts above the model's IJ (gravity does not care where).
    ``cutoff_hz``: zero-phase 2nd-order Butterworth on the joint trajectories (None: unfiltered)."""
    from scipy.interpolate import CubicSpline
    from scipy.spatial.transform import Rotation

    p = np.asarray(origin_m, dtype=float)
    R = np.asarray(axes, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or R.shape != (p.shape[0], 3, 3) or p.shape[0] < 2:
        raise SynergistError(f"trunk: origin {p.shape} / axes {R.shape} must be T x 3 and T x 3 x 3, T >= 2")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(R))):
        raise SynergistError("trunk: the thorax pose holds NaN or infinite values (gaps must be filled first)")
    ij = np.asarray(model_ij_m, dtype=float)
    offset = np.r_[ij[:2] - p[0, :2], 0.0] if ground_origin else np.zeros(3)
    trans = p + offset - ij  # slide displacements of the model's IJ from its rest position
    body = Rotation.from_matrix(R @ np.asarray(axes0, dtype=float).T)
    euler = np.unwrap(body.as_euler("ZXY"), axis=0)
    q = _lowpass(np.concatenate([trans, euler], axis=1), float(rate_hz), cutoff_hz)
    s = CubicSpline(np.arange(q.shape[0]) / float(rate_hz), q, axis=0)
    t = np.arange(q.shape[0]) / float(rate_hz)
    return BaseTrajectory(float(rate_hz), q, s(t, 1), s(t, 2))


def sample_times(ja, rate_hz=100.0, n_frames=None):
    """Sample times (n,) s from a ``JointAngles``' first frame at ``rate_hz`` (Hz): ``n_frames``
    samples, default as many as fit in the recording."""
    if n_frames is None:
        n_frames = int(np.floor((len(ja.time_s) - 1) / float(ja.rate_hz) * rate_hz + 1e-9)) + 1
    return np.arange(int(n_frames)) / float(rate_hz)


def from_joint_angles(ja, t_out_s, model_ij_m, axes0, cutoff_hz=10.0):
    """:class:`BaseTrajectory` at the times ``t_out_s`` (s from the recording's first sample,
    evenly spaced) from an ``analysis.angles`` ``JointAngles`` (``thorax_origin_m``,
    ``thorax_axes``): resampled (linear for IJ, spherical for the orientation; held at the
    ends), mirrored with the arm for a left arm (the angles are mirrored to read as a right
    arm), then :func:`from_thorax`."""
    from scipy.spatial.transform import Rotation, Slerp

    if getattr(ja, "thorax_origin_m", None) is None or getattr(ja, "thorax_axes", None) is None:
        raise SynergistError(f"{getattr(ja, 'source', '') or 'angles'}: no thorax pose for the trunk")
    t_out = np.asarray(t_out_s, dtype=float)
    if t_out.ndim != 1 or t_out.size < 2 or not np.all(np.diff(t_out) > 0):
        raise SynergistError("trunk: the output times must be at least 2 increasing values (s)")
    rate_hz = 1.0 / float(t_out[1] - t_out[0])
    t_in = np.arange(len(ja.time_s)) / float(ja.rate_hz)
    origin = np.asarray(ja.thorax_origin_m, dtype=float)
    axes = np.asarray(ja.thorax_axes, dtype=float)
    if ja.side == "L":  # the arm was mirrored to a right arm: mirror the trunk with it
        origin = origin * np.array([1.0, -1.0, 1.0])
        axes = np.swapaxes(np.swapaxes(axes, 1, 2) * np.array([1.0, -1.0, 1.0]), 1, 2)
        axes[:, :, 2] *= -1.0
    ok = np.all(np.isfinite(origin), axis=1) & np.all(np.isfinite(axes), axis=(1, 2))
    if ok.sum() < 2:
        raise SynergistError(f"{getattr(ja, 'source', '') or 'angles'}: the thorax pose is missing")
    ts = np.clip(t_out, t_in[ok][0], t_in[ok][-1])
    o = np.stack([np.interp(ts, t_in[ok], origin[ok, i]) for i in range(3)], axis=1)
    R = Slerp(t_in[ok], Rotation.from_matrix(axes[ok]))(ts).as_matrix()
    return from_thorax(o, R, rate_hz, model_ij_m, axes0, cutoff_hz=cutoff_hz)


def for_frames(base, n_frames, who):
    """``base`` cut to its first ``n_frames`` (a rollout up to the release uses the first frames);
    None stays None; a shorter trajectory is a one-line error naming ``who``."""
    if base is None or base.n_frames == n_frames:
        return base
    if base.n_frames < n_frames:
        raise SynergistError(f"{who}: the trunk trajectory has {base.n_frames} frames, the excitations {n_frames}")
    return base.head(n_frames)


def at_rest(n_frames, rate_hz):
    """A base that does not move (the fixed-trunk case), ``n_frames`` samples."""
    z = np.zeros((int(n_frames), len(BASE_DOFS)))
    return BaseTrajectory(float(rate_hz), z, z.copy(), z.copy())


def pose(base, k):
    """World pose of the base at sample ``k``: (translation (3,) m, rotation (3 x 3))."""
    from scipy.spatial.transform import Rotation

    q = base.qpos[k]
    return q[:3].copy(), Rotation.from_euler("ZXY", q[3:]).as_matrix()
