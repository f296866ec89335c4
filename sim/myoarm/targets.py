"""Targets for MyoArm from markers: ISB angles -> MoBL-ARMS coordinates, and the trunk (bpy-free).

Input: ``analysis.angles.joint_angles.JointAngles`` (ISB, Wu et al. 2005; a left arm is
mirrored to read as a right arm). Relations to the MoBL-ARMS coordinates of MyoArm:

- shoulder: MoBL-ARMS rotates the humerus about the thorax Y (``elv_angle``), the rotated X
  (``shoulder_elv``), then ``shoulder1_r2`` = -elv_angle and ``shoulder_rot`` about the
  humerus Y, so plane ~ elv_angle, elevation ~ shoulder_elv, ISB axial rotation ~
  shoulder_rot - elv_angle; the model's axes are a few degrees off the ideal ones, so the
  three coordinates are solved per frame (``scipy.optimize.least_squares`` on the rotation
  vector between the ISB humerus-thorax rotation and the model's, through
  ``mujoco.mj_kinematics``, warm-started from the previous frame); values outside the joint
  ranges are clipped and counted.
- elbow_flexion = ISB elbow flexion; pro_sup = ISB pronation - 90 deg (MoBL-ARMS's 0 is the
  neutral forearm, thumb forward; ISB's 0 the anatomical, palm-forward position; pronation
  positive in both); flexion = ISB wrist flexion (palmar +); deviation = ISB wrist deviation
  (ulnar +), all clipped into the joint ranges.

Frames where a target is not defined (NaN, e.g. marker gaps) are left out of the targets.
The trunk: :func:`base.from_thorax` on the recorded thorax (IJ origin and ISB axes), mirrored
with the arm for a left-handed thrower. Everything is resampled to ``rate_hz`` (linear for
angles and positions, spherical for the thorax orientation).
"""

from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from ...errors import SynergistError
from . import simulate as MS
from . import spec as Sp

PRO_SUP_OFFSET_RAD = np.pi / 2


@dataclass
class Targets:
    t: np.ndarray              # (T,) s from the first sample
    q: np.ndarray              # (T x 7) rad, MoBL-ARMS coordinates, NaN where undefined
    base: object               # base.BaseTrajectory or None
    rate_hz: float
    side: str
    notes: list = field(default_factory=list)

    @property
    def frames(self):
        """Frames where all seven targets are defined."""
        return np.flatnonzero(np.all(np.isfinite(self.q), axis=1))

    def q0(self):
        """The first fully defined pose (7,) rad."""
        f = self.frames
        if f.size == 0:
            raise SynergistError("targets: no frame has all seven arm angles")
        return self.q[f[0]].copy()


def _resample(x, t_in, t_out):
    x = np.asarray(x, dtype=float)
    out = np.full((len(t_out),) + x.shape[1:], np.nan)
    flat = x.reshape(len(t_in), -1)
    of = out.reshape(len(t_out), -1)
    for j in range(flat.shape[1]):
        ok = np.isfinite(flat[:, j])
        if ok.sum() >= 2:
            v = np.interp(t_out, t_in[ok], flat[ok, j], left=np.nan, right=np.nan)
            # no bridging over long gaps: NaN where the nearest finite sample is > 1.5 periods away
            near = np.min(np.abs(t_out[:, None] - t_in[ok][None, :]), axis=1) if ok.sum() < 5000 else 0
            v[near > 1.5 * (t_in[1] - t_in[0])] = np.nan
            of[:, j] = v
    return out


def shoulder_coordinates(model, plane, elevation, rotation):
    """MoBL-ARMS (elv_angle, shoulder_elv, shoulder_rot) (T x 3 rad) whose humerus-thorax
    rotation matches the ISB Y-X-Y angles, frame by frame; NaN where an input is."""
    inf = MS.info(model)
    data = mujoco.MjData(model)
    torso, hum = model.body("torso").id, model.body("humerus_r").id
    R_isb = np.full((len(plane), 3, 3), np.nan)
    ok = np.isfinite(plane) & np.isfinite(elevation) & np.isfinite(rotation)
    R_isb[ok] = Rotation.from_euler("YXY", np.c_[plane[ok] + np.pi, elevation[ok], rotation[ok] + np.pi]).as_matrix()
    lo, hi = inf.range[:3, 0], inf.range[:3, 1]

    qpos0, rlo, rhi = model.qpos0.copy(), inf.range[:, 0], inf.range[:, 1]

    def rel(x):
        # MS.initial_state's pose (the reset qpos, the arm DoF clipped into their ranges, the couplings'
        # passes), set directly: the same qpos bit for bit without a full-physics state per residual
        q = qpos0.copy()
        q[inf.qadr] = np.clip(np.r_[x, np.zeros(4)], rlo, rhi)
        for _ in range(3):
            for qa1, _, qa2, _, c in inf.couplings:
                v = q[qa2]
                q[qa1] = c[0] + v * (c[1] + v * (c[2] + v * (c[3] + v * c[4])))
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        return data.xmat[torso].reshape(3, 3).T @ data.xmat[hum].reshape(3, 3)

    out = np.full((len(plane), 3), np.nan)
    guess = None
    for k in np.flatnonzero(ok):
        approx = np.array([plane[k], elevation[k], rotation[k] + plane[k]])
        x0 = approx if guess is None else guess
        fun = lambda x: Rotation.from_matrix(R_isb[k].T @ rel(x)).as_rotvec()  # noqa: E731
        sol = least_squares(fun, np.clip(x0, lo - 1.0, hi + 1.0), method="lm", xtol=1e-10, ftol=1e-10)
        if np.linalg.norm(sol.fun) > 1e-3 and guess is not None:  # warm start failed: restart
            sol = least_squares(fun, approx, method="lm", xtol=1e-10, ftol=1e-10)
        out[k] = sol.x
        guess = sol.x
    # a full turn of plane or rotation is the same pose: keep them near the approximations
    for j in (0, 2):
        col = out[:, j]
        m = np.isfinite(col)
        if m.any():
            col[m] = np.unwrap(col[m])
            ref = plane if j == 0 else rotation + plane
            col[m] -= 2 * np.pi * np.round(np.nanmedian(col[m] - ref[m]) / (2 * np.pi))
    return out


def from_angles(ja, model, rate_hz=100.0, trunk=True, cutoff_hz=10.0):
    """:class:`Targets` (and the trunk's trajectory) at ``rate_hz`` from joint angles ``ja``."""
    if ja.rate_hz <= 0 or len(ja.time_s) < 2:
        raise SynergistError(f"{ja.source or 'angles'}: too few samples for targets")
    inf = MS.info(model)
    t_in = np.arange(len(ja.time_s)) / float(ja.rate_hz)
    n_out = int(np.floor(t_in[-1] * rate_hz + 1e-9)) + 1
    t_out = np.arange(n_out) / float(rate_hz)
    A = {k: _resample(np.asarray(v, dtype=float), t_in, t_out) for k, v in ja.angles.items()}
    q, notes = coordinates(model, A)
    base = None
    if trunk:
        from ..base import from_joint_angles  # resampled, mirrored with a left arm (shared: sim/base.py)

        base = from_joint_angles(ja, t_out, Sp.base_point(model), Sp.THORAX_AXES0, cutoff_hz=cutoff_hz)
        if inf.kinematic:
            base = prescribed(base, q, inf.kinematic, cutoff_hz)
            notes.append(f"kinematic (prescribed from the markers): {', '.join(inf.kinematic)}; muscle-driven: "
                         f"{', '.join(d for d in Sp.DOFS if d not in inf.kinematic)}")
    return Targets(t_out, q, base, float(rate_hz), ja.side, notes)


def coordinates(model, A):
    """(T x 7 MoBL-ARMS coordinates in rad, notes) of ISB angles ``A`` {dof: (T,) rad}: the
    shoulder solved by :func:`shoulder_coordinates`, the rest by the relations above; values
    outside the joint ranges clipped (a note says how many), NaN kept."""
    inf = MS.info(model)
    notes = []
    q = np.full((len(A["elbow_flexion"]), len(Sp.DOFS)), np.nan)
    q[:, :3] = shoulder_coordinates(model, A["shoulder_plane"], A["shoulder_elevation"], A["shoulder_rotation"])
    q[:, 3] = A["elbow_flexion"]
    q[:, 4] = A["forearm_pronation"] - PRO_SUP_OFFSET_RAD
    q[:, 5] = A["wrist_flexion"]
    q[:, 6] = A["wrist_deviation"]
    for d, frames in outside_published(q).items():
        if frames and not np.allclose(np.degrees(inf.range[Sp.DOFS.index(d)]), Sp.PUBLISHED_RANGES_DEG[d], atol=0.1):
            lo, hi = Sp.PUBLISHED_RANGES_DEG[d]
            notes.append(f"{d}: {frames} frames outside the published range [{lo:.0f}, {hi:.0f}] deg, inside the "
                         f"model's widened range (soft limit)")
    for j, d in enumerate(Sp.DOFS):
        col = q[:, j]
        m = np.isfinite(col)
        out = m & ((col < inf.range[j, 0]) | (col > inf.range[j, 1]))
        if out.any():
            notes.append(f"{d}: {int(out.sum())} of {int(m.sum())} frames outside the joint range "
                         f"[{np.degrees(inf.range[j, 0]):.0f}, {np.degrees(inf.range[j, 1]):.0f}] deg, clipped "
                         f"(target span {np.degrees(np.nanmin(col)):.0f}..{np.degrees(np.nanmax(col)):.0f} deg)")
        col[m] = np.clip(col[m], inf.range[j, 0], inf.range[j, 1])
    return q, notes


def outside_published(q):
    """{dof: frames of ``q`` (T x 7 rad) outside MoBL-ARMS's published range} (NaN frames not counted)."""
    q = np.asarray(q, dtype=float)
    out = {}
    for j, d in enumerate(Sp.DOFS):
        lo, hi = np.radians(Sp.PUBLISHED_RANGES_DEG[d])
        col = q[:, j]
        out[d] = int(np.sum(np.isfinite(col) & ((col < lo - 1e-9) | (col > hi + 1e-9))))
    return out


def prescribed(base, q, dofs, cutoff_hz=10.0):
    """The trunk's :class:`base.BaseTrajectory` with the prescribed arm DoF ``dofs`` (names of
    ``spec.DOFS``, in that order: ``Options.kinematic``) appended as columns 6.. : their
    target angles ``q`` (T x 7 rad, NaN where undefined: bridged linearly, held at the ends),
    zero-phase low-passed at ``cutoff_hz`` like the trunk, rates from a cubic spline."""
    from scipy.interpolate import CubicSpline

    from ..base import BaseTrajectory, _lowpass

    q = np.asarray(q, dtype=float)
    cols = [Sp.DOFS.index(d) for d in dofs]
    T = q.shape[0]
    k = np.arange(T)
    x = np.empty((T, len(cols)))
    for j, c in enumerate(cols):
        ok = np.isfinite(q[:, c])
        if ok.sum() < 2:
            raise SynergistError(f"targets: the prescribed DoF {Sp.DOFS[c]} has fewer than 2 defined frames")
        x[:, j] = np.interp(k, k[ok], q[ok, c])
    x = _lowpass(x, base.rate_hz, cutoff_hz)
    s = CubicSpline(k / base.rate_hz, x, axis=0)
    t = k / base.rate_hz
    return BaseTrajectory(base.rate_hz, np.concatenate([base.qpos, x], axis=1),
                          np.concatenate([base.qvel, s(t, 1)], axis=1), np.concatenate([base.qacc, s(t, 2)], axis=1))
