"""Activations from motion on MyoArm: inverse dynamics in its seven arm coordinates (bpy-free).

MyoArm (``sim/myoarm``) moves its shoulder girdle and ``shoulder1_r2`` through joint
equality constraints, polynomials q1 = p(q2) of another joint (the MoBL-ARMS rhythm), and
its trunk follows the recording through a prescribed base (``sim/myoarm/base.py``). For
inverse dynamics the recorded seven arm coordinates q (``sim.myoarm.spec.DOFS``) are spread
to every joint: coupled joints by their polynomials (rates p'(q2) qd2, accelerations
p''(q2) qd2^2 + p'(q2) qdd2), the base by its trajectory; ``mujoco.mj_inverse`` gives the
generalised forces of all joints, and the generalised forces in the seven independent
coordinates are G^T qfrc (G = d qvel / d qd7, the coupling Jacobian: ideal constraints do no
work along it). The muscle torques are projected the same way, G^T R^T (gain a + bias), so
``sim/static_opt.py`` and ``analysis/motion_synergies.py`` work on these maps unchanged.

:func:`track` is the computed-muscle-control pass (``sim/cmc.py``) on MyoArm: it steps the
model with the base's controls and starts from ``sim.myoarm.simulate.initial_state``, so
``sim.myoarm.simulate.simulate`` of its excitations replays it exactly.
"""

import time

import mujoco
import numpy as np
from scipy.interpolate import CubicSpline

from ..errors import SynergistError
from . import cmc as CM
from . import inverse as I
from . import static_opt as SO
from .myoarm import simulate as MSim
from .myoarm import spec as Sp

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


def _poly(c, x):
    return (c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * c[4]))),
            c[1] + x * (2 * c[2] + x * (3 * c[3] + x * 4 * c[4])),
            2 * c[2] + x * (6 * c[3] + x * 12 * c[4]))


def spread(model, data, q, qd, qdd, base=None, k=0):
    """Set qpos / qvel / qacc of ``data`` from the seven arm coordinates (rad, rad/s, rad/s^2),
    the couplings, and the base trajectory at frame ``k`` (at rest without one)."""
    inf = MSim.info(model)
    data.qpos[:] = model.qpos0
    data.qvel[:] = 0.0
    data.qacc[:] = 0.0
    data.qpos[inf.qadr], data.qvel[inf.vadr], data.qacc[inf.vadr] = q, qd, qdd
    for _ in range(3):  # chains of couplings settle in a few passes
        for qa1, va1, qa2, va2, c in inf.couplings:
            p, dp, ddp = _poly(c, data.qpos[qa2])
            data.qpos[qa1] = p
            data.qvel[va1] = dp * data.qvel[va2]
            data.qacc[va1] = ddp * data.qvel[va2] ** 2 + dp * data.qacc[va2]
    if base is not None and inf.has_base:
        data.qpos[inf.base_qadr], data.qvel[inf.base_vadr] = base.qpos[k], base.qvel[k]
        data.qacc[inf.base_vadr] = base.qacc[k]


def coupling_jacobian(model, data):
    """G (nv x 7): d qvel / d qd7 at the configuration of ``data`` (couplings are linear in
    the rates; the base's rates do not depend on the arm's)."""
    inf = MSim.info(model)
    G = np.zeros((model.nv, len(Sp.DOFS)))
    for j in range(len(Sp.DOFS)):
        v = np.zeros(model.nv)
        v[inf.vadr[j]] = 1.0
        for _ in range(3):
            for qa1, va1, qa2, va2, c in inf.couplings:
                v[va1] = _poly(c, data.qpos[qa2])[1] * v[va2]
        G[:, j] = v
    return G


def inverse_dynamics(model, q, rate_hz, base=None, cutoff_hz=None):
    """:class:`sim.inverse.InverseResult` of the seven arm coordinates ``q`` (T x 7 rad at
    ``rate_hz``) on MyoArm, torques (N m) in those coordinates; ``base`` the trunk's
    trajectory (same frames) or None. The result also carries ``G`` (T x nv x 7)."""
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != len(Sp.DOFS):
        raise SynergistError(f"myoarm inverse dynamics: angles of shape {q.shape} are not T x 7 ({', '.join(Sp.DOFS)})")
    if base is not None and base.n_frames != q.shape[0]:
        raise SynergistError(f"myoarm inverse dynamics: the trunk has {base.n_frames} frames, the angles {q.shape[0]}")
    qs, qd, qdd = I.derivatives(q, rate_hz, cutoff_hz)
    data = mujoco.MjData(model)
    T = q.shape[0]
    tau = np.empty((T, len(Sp.DOFS)))
    Gs = np.empty((T, model.nv, len(Sp.DOFS)))
    for k in range(T):
        spread(model, data, qs[k], qd[k], qdd[k], base, k)
        mujoco.mj_inverse(model, data)
        Gs[k] = coupling_jacobian(model, data)
        tau[k] = Gs[k].T @ data.qfrc_inverse
    if not np.all(np.isfinite(tau)):
        raise SynergistError("myoarm inverse dynamics: MuJoCo returned non-finite torques (check the angles)")
    res = I.InverseResult(joints=list(Sp.DOFS), t=np.arange(T) / float(rate_hz), q=qs, qd=qd, qdd=qdd, tau=tau,
                          rate_hz=float(rate_hz), kinematic={}, cutoff_hz=cutoff_hz)
    res.G, res.base = Gs, base
    return res


def _torque_map(model, data, act_ids, G):
    mujoco.mj_fwdPosition(model, data)
    mujoco.mj_fwdVelocity(model, data)
    R = SO.moment_matrix(model, data)[act_ids] @ G          # nm x 7
    actadr = model.actuator_actadr[act_ids]
    data.act[actadr] = 0.0
    mujoco.mj_fwdActuation(model, data)
    bias = data.actuator_force[act_ids].copy()
    data.act[actadr] = 1.0
    mujoco.mj_fwdActuation(model, data)
    gain = data.actuator_force[act_ids] - bias
    data.act[actadr] = 0.0
    return R.T * gain[None, :], R.T @ bias


def torque_maps(model, inv):
    """(A (T x 7 x muscles), c (T x 7), muscle names) for ``sim/static_opt.py``."""
    inf = MSim.info(model)
    data = mujoco.MjData(model)
    T = inv.q.shape[0]
    nm = len(inf.muscles)
    A = np.empty((T, len(Sp.DOFS), nm))
    c = np.empty((T, len(Sp.DOFS)))
    for k in range(T):
        spread(model, data, inv.q[k], inv.qd[k], inv.qdd[k], inv.base, k)
        A[k], c[k] = _torque_map(model, data, inf.muscles, inv.G[k])
    return A, c, list(inf.muscle_names)


def track(model, q_target, rate_hz, W=None, base=None, omega_hz=4.0, weight=SO.TORQUE_WEIGHT, cutoff_hz=None,
          dof_weights=None, progress=None):
    """Computed muscle control on MyoArm (see ``sim/cmc.py``): excitations (or synergy
    coefficients with ``W``, muscles x N) that make the simulation track ``q_target``
    (T x 7 rad). Returns a :class:`sim.cmc.CMCResult` (q the simulated seven coordinates)."""
    t0 = time.perf_counter()
    inf = MSim.info(model)
    qs, _, _ = I.derivatives(q_target, rate_hz, cutoff_hz)
    T = qs.shape[0]
    h = 1.0 / float(rate_hz)
    n_sub = MSim.steps_per_sample(model, rate_hz)
    spline = CubicSpline(np.arange(T) * h, qs, axis=0)
    qd_ref = spline(np.arange(T) * h, 1)
    qdd_mid = spline(np.arange(T) * h + 0.5 * h, 2)
    wn = 2.0 * np.pi * omega_hz
    kp, kv = wn * wn, 2.0 * wn
    nm = len(inf.muscles)
    wvec = np.full(len(Sp.DOFS), float(weight)) * (1.0 if dof_weights is None else np.asarray(dof_weights, float))
    upper = None if W is None else np.ones(W.shape[1])
    prm = SO.activation_params(model, inf.muscles)
    base_ctrl = None
    if base is not None:
        if base.n_frames != T:
            raise SynergistError(f"myoarm tracking: the trunk has {base.n_frames} frames, the targets {T}")
        base_ctrl = base.controls(n_sub, model.opt.timestep)
    sim = mujoco.MjData(model)
    probe = mujoco.MjData(model)
    u = np.zeros((T, nm))
    act = np.zeros((T, nm))
    q = np.zeros((T, len(Sp.DOFS)))
    qd = np.zeros((T, len(Sp.DOFS)))
    res = np.zeros((T, len(Sp.DOFS)))
    coef = np.zeros((T, W.shape[1])) if W is not None else None
    for k in range(T):
        q[k], qd[k] = sim.qpos[inf.qadr], sim.qvel[inf.vadr]
        if k:
            act[k] = sim.act[inf.act_adr]
            acc = qdd_mid[k] + kv * (qd_ref[k] - qd[k]) + kp * (qs[k] - q[k])
        else:
            acc = qdd_mid[0]
        if k == T - 1:
            u[k], res[k] = u[k - 1], res[k - 1]
            if coef is not None:
                coef[k] = coef[k - 1]
            break
        # inverse dynamics at the simulated state (k = 0: the recorded start), desired qacc
        qk, qdk = (qs[0], qd_ref[0]) if k == 0 else (q[k], qd[k])
        spread(model, probe, qk, qdk, acc, base, k)
        if k:  # the coupled joints and the base as simulated
            probe.qpos[:], probe.qvel[:] = sim.qpos, sim.qvel
        mujoco.mj_inverse(model, probe)
        G = coupling_jacobian(model, probe)
        tau = G.T @ probe.qfrc_inverse
        A, c0 = _torque_map(model, probe, inf.muscles, G)
        if k == 0:
            x = CM._solve(A, c0, tau, wvec, W, upper, np.ones(nm), np.zeros(nm))
        else:
            up = u[k - 1] > act[k]
            for _ in range(2):
                alpha = CM._response(act[k], up, prm, model.opt.timestep, n_sub)
                x = CM._solve(A, c0, tau, wvec, W, upper, alpha, act[k])
                uk = np.clip(W @ x, 0.0, 1.0) if W is not None else x
                if np.array_equal(uk > act[k], up):
                    break
                up = uk > act[k]
        u[k] = np.clip(W @ x, 0.0, 1.0) if W is not None else x
        if coef is not None:
            coef[k] = x
        if k == 0:  # the state sim.myoarm.simulate starts from: recorded pose, settled activations
            start = MSim.initial_state(model, qs[0], qd_ref[0], u[0][None], base)[0]
            mujoco.mj_setState(model, sim, start, _FULL)
            q[0], qd[0] = sim.qpos[inf.qadr], sim.qvel[inf.vadr]
            act[0] = u[0]
        _, mean_act = SO.step_activation(u[k], act[k], prm, model.opt.timestep, n_sub)
        res[k] = tau - (A @ mean_act + c0)
        sim.ctrl[inf.muscles] = u[k]
        for s in range(n_sub):
            if base_ctrl is not None:
                sim.ctrl[inf.base_act] = base_ctrl[k * n_sub + s]
            mujoco.mj_step(model, sim)
        if progress is not None and k % 20 == 0:
            progress(k / (T - 1), f"myoarm tracking: sample {k} of {T}")
        if not np.all(np.isfinite(sim.qpos)):
            raise SynergistError(f"myoarm tracking: the simulation diverged at t = {k * h:.3f} s")
    return CM.CMCResult(muscles=list(inf.muscle_names), joints=list(Sp.DOFS), u=u, act=act, q=q, qd=qd,
                        residual=res, r2=CM._r2(q, qs, Sp.DOFS), c=coef, seconds=time.perf_counter() - t0,
                        omega_hz=float(omega_hz))
