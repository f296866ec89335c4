"""The trunk's prescribed trajectory: recorded thorax pose -> the MyoArm base joints (bpy-free).

The base (``spec.BASE_DOFS``: slides x, y, z along the world axes, then hinges about the
body's z, x, y axes) carries the torso scaffold. Its pose is the recorded thorax's:
translation = recorded IJ - model IJ at rest (m), rotation R(t) = R_thorax(t) R_thorax0^T
(R_thorax: columns the ISB thorax axes X anterior, Y superior, Z right in the lab frame,
z up; R_thorax0 = ``spec.THORAX_AXES0``, the model's at rest), decomposed as intrinsic
Z-X-Y Euler angles (``scipy.spatial.transform.Rotation``), unwrapped over time. A cubic
spline through the (optionally zero-phase low-pass filtered) samples gives the base's
qpos, qvel and qacc at every physics step; the base actuators' controls
u = qacc + w^2 qpos + 2 w qvel make it follow them (see ``spec``).
"""

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from ...errors import SynergistError
from . import spec as Sp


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
        return CubicSpline(np.arange(self.n_frames) / self.rate_hz, self.qpos, axis=0)

    def controls(self, n_sub, timestep_s):
        """Base actuator controls ((T-1) n_sub x 6) for the physics steps, each evaluated at
        its step's start time."""
        s = self.spline()
        t = np.arange((self.n_frames - 1) * n_sub) * timestep_s
        w = Sp.BASE_OMEGA
        return s(t, 2) + w * w * s(t) + 2.0 * w * s(t, 1)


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


def from_thorax(origin_m, axes, rate_hz, model_ij_m, cutoff_hz=10.0, ground_origin=True):
    """:class:`BaseTrajectory` from the recorded thorax: ``origin_m`` (T x 3) IJ in the lab (m,
    z up), ``axes`` (T x 3 x 3) rotation matrices whose columns are the ISB thorax axes in
    the lab; ``model_ij_m`` (3,) the model's IJ at rest (``spec.base_point``). With
    ``ground_origin`` the horizontal lab position is moved so that the base starts above
    the world origin (gravity does not care where). ``cutoff_hz``: zero-phase 2nd-order
    Butterworth on the joint trajectories (None: unfiltered)."""
    p = np.asarray(origin_m, dtype=float)
    R = np.asarray(axes, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or R.shape != (p.shape[0], 3, 3) or p.shape[0] < 2:
        raise SynergistError(f"trunk: origin {p.shape} / axes {R.shape} must be T x 3 and T x 3 x 3, T >= 2")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(R))):
        raise SynergistError("trunk: the thorax pose holds NaN or infinite values (gaps must be filled first)")
    ij = np.asarray(model_ij_m, dtype=float)
    offset = np.r_[ij[:2] - p[0, :2], 0.0] if ground_origin else np.zeros(3)
    trans = p + offset - ij  # slide displacements of the model's IJ from its rest position
    body = Rotation.from_matrix(R @ Sp.THORAX_AXES0.T)
    euler = np.unwrap(body.as_euler("ZXY"), axis=0)
    q = _lowpass(np.concatenate([trans, euler], axis=1), float(rate_hz), cutoff_hz)
    s = CubicSpline(np.arange(q.shape[0]) / float(rate_hz), q, axis=0)
    t = np.arange(q.shape[0]) / float(rate_hz)
    return BaseTrajectory(float(rate_hz), q, s(t, 1), s(t, 2))


def at_rest(n_frames, rate_hz):
    """A base that does not move (the fixed-trunk case), ``n_frames`` samples."""
    z = np.zeros((int(n_frames), len(Sp.BASE_DOFS)))
    return BaseTrajectory(float(rate_hz), z, z.copy(), z.copy())


def pose(base, k):
    """World pose of the base at sample ``k``: (translation (3,) m, rotation (3 x 3))."""
    q = base.qpos[k]
    return q[:3].copy(), Rotation.from_euler("ZXY", q[3:]).as_matrix()
