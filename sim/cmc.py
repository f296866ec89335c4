"""Computed muscle control: a feedback pass that makes the forward simulation track (bpy-free).

Static optimisation of the recorded motion (``sim/static_opt.py``) gives activations that
reproduce the recorded torques, but a forward simulation driven by them drifts (integration
error, activation lag, unmodelled dynamics). Computed muscle control (Thelen, Anderson & Delp
2003, OpenSim's CMC) closes the loop: the arm is simulated sample by sample, and at each
sample k, from the simulated state (q, qd),

    qdd* = qdd_rec(t_k + h/2) + k_v (qd_rec(t_k) - qd) + k_p (q_rec(t_k) - q)

(k_p = w^2, k_v = 2 w, w = 2 pi ``omega_hz``: a critically damped error), the inverse
dynamics of qdd* at that state (``mujoco.mj_inverse``) gives the torques, static
optimisation at that state the activations a*, and the excitations u_k held over the
sample interval are those whose mean activation over it is a* (MuJoCo's activation dynamics
inverted, ``static_opt.excitation_for``). The excitations u (T x muscles) are the result: the
open-loop forward simulation driven by u is exactly the tracked one (same initial state: the
recorded pose and rates, activations settled at u_0, as ``sim.thesis.simulate.simulate``).

With ``W`` (muscles x N synergies) the static optimisation is done in synergy space (the
unknowns are the coefficients c(t) in [0, 1], the F-curve range, a = W c): the tracking pass then yields c_i(t)
curves that drive the given synergies along the recording as closely as they can.
"""

import time
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.interpolate import CubicSpline

from ..analysis import metrics
from ..errors import SynergistError
from . import inverse as I
from . import static_opt as SO
from .thesis.description import DOFS


@dataclass
class CMCResult:
    """u (T x nm) excitations, act (T x nm) activations, q / qd (T x ndof) simulated
    angles rad / rates rad/s, residual (T x ndof) N m unmet torque, c (T x N) coefficients
    (synergy space only), r2 per joint of q against the recording."""

    muscles: list
    joints: list
    u: np.ndarray
    act: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    residual: np.ndarray
    r2: dict
    c: np.ndarray = None
    seconds: float = 0.0
    omega_hz: float = 0.0


def _r2(q, ref, joints):
    """{joint: r^2} of q against the recording ref (T x joints): ``analysis.metrics``'s rule."""
    return metrics.r2_columns(q, ref, list(joints))


def _response(act, up, prm, dt, n):
    """alpha (nm,): the mean activation over ``n`` Euler steps of ``dt`` s from ``act`` with an
    excitation u held is act + alpha (u - act) (time constant frozen at act, rising where ``up``)."""
    tau = np.where(up, prm[:, 0] * (0.5 + 1.5 * act), prm[:, 1] / (0.5 + 1.5 * act))
    beta = np.clip(dt / np.maximum(tau, 1e-10), 0.0, 1.0)
    gamma = np.mean((1.0 - beta)[None, :] ** np.arange(n)[:, None], axis=0)
    return 1.0 - gamma


def _solve(A, c0, tau, weight, W, upper, alpha, act, ref=None, ref_weight=0.0):
    """Excitations (nm,) or coefficients (N,) x for one sample: the torque of the mean
    activation act + alpha (u - act), u = x or W x, matches tau (weighted by ``weight``) with
    the least sum of squared excitations (plus ``ref_weight`` ||x - ref||^2 when ``ref`` is given)."""
    from scipy.optimize import lsq_linear

    base = A @ ((1.0 - alpha) * act) + c0
    Wm = np.eye(A.shape[1]) if W is None else W
    M = A @ (alpha[:, None] * Wm)
    n = M.shape[1]
    hi = np.ones(n) if upper is None else upper
    w = np.broadcast_to(np.asarray(weight, dtype=float), tau.shape)
    lhs = np.vstack([w[:, None] * M, Wm])
    rhs = np.concatenate([w * (tau - base), np.zeros(Wm.shape[0])])
    if ref is not None and ref_weight > 0:
        lhs = np.vstack([lhs, np.sqrt(ref_weight) * np.eye(n)])
        rhs = np.concatenate([rhs, np.sqrt(ref_weight) * np.asarray(ref, dtype=float)])
    return np.clip(lsq_linear(lhs, rhs, bounds=(np.zeros(n), hi), method="bvls", tol=1e-12).x, 0.0, hi)


def computed_muscle_control(model, q_target, rate_hz=100.0, joints=DOFS, muscles=None, W=None,
                            omega_hz=8.0, weight=SO.TORQUE_WEIGHT, cutoff_hz=None, progress=None,
                            dof_weights=None):
    """Track ``q_target`` (T x len(joints), rad, at ``rate_hz`` Hz) with the muscles of
    ``model`` (all other joints stay at qpos0; the model must have no other actuators that
    need controls). ``W`` optional (nm x N) synergy weights (synergy-space tracking);
    ``omega_hz`` (Hz) the feedback bandwidth; ``weight`` (1/N m) of the torque equations;
    ``cutoff_hz`` optional low-pass of the recording before differentiation; ``dof_weights``
    optional (ndof,) multipliers of ``weight`` per joint (e.g. 1 / the joint's RMS torque);
    ``progress(fraction, msg)`` may raise ``errors.Cancelled``. Returns a :class:`CMCResult`."""
    t0 = time.perf_counter()
    joints = list(joints)
    act_ids, names = SO.muscle_actuators(model, muscles)
    qadr, vadr = I.joint_addresses(model, joints)
    if not (np.isfinite(omega_hz) and omega_hz > 0):
        raise SynergistError(f"computed muscle control: omega_hz = {omega_hz!r} must be > 0")
    qs, _, _ = I.derivatives(q_target, rate_hz, cutoff_hz)
    if qs.ndim != 2 or qs.shape[1] != len(joints):
        raise SynergistError(f"computed muscle control: targets of shape {qs.shape} are not T x {len(joints)}")
    T = qs.shape[0]
    h = 1.0 / float(rate_hz)
    n_sub = int(round(h / model.opt.timestep))
    if n_sub < 1 or abs(h / model.opt.timestep - n_sub) > 1e-6:
        raise SynergistError(f"computed muscle control: {rate_hz} Hz is not a whole fraction of the physics rate")
    spline = CubicSpline(np.arange(T) * h, qs, axis=0)
    qd_ref = spline(np.arange(T) * h, 1)
    qdd_mid = spline(np.arange(T) * h + 0.5 * h, 2)
    wn = 2.0 * np.pi * omega_hz
    kp, kv = wn * wn, 2.0 * wn
    upper = None
    if W is not None:
        W = np.asarray(W, dtype=float)
        if W.ndim != 2 or W.shape[0] != len(names) or np.any(W < 0):
            raise SynergistError(f"computed muscle control: W of shape {W.shape} is not a non-negative "
                                 f"{len(names)} x N matrix")
        upper = np.ones(W.shape[1])  # c_i in [0, 1], the F-curve range of the synergy controls
    wvec = np.full(len(joints), float(weight))
    if dof_weights is not None:
        dw = np.asarray(dof_weights, dtype=float)
        if dw.shape != (len(joints),) or np.any(dw < 0) or not np.all(np.isfinite(dw)):
            raise SynergistError(f"computed muscle control: dof_weights {dof_weights!r} must be {len(joints)} numbers >= 0")
        wvec = wvec * dw
    prm = SO.activation_params(model, act_ids)
    actadr = model.actuator_actadr[act_ids]
    if np.any(actadr < 0):
        raise SynergistError("computed muscle control: every muscle needs activation dynamics")
    sim = mujoco.MjData(model)
    probe = mujoco.MjData(model)
    sim.qpos[qadr], sim.qvel[vadr] = qs[0], qd_ref[0]
    u = np.zeros((T, len(names)))
    act = np.zeros((T, len(names)))
    q = np.zeros((T, len(joints)))
    qd = np.zeros((T, len(joints)))
    res = np.zeros((T, len(joints)))
    coef = np.zeros((T, W.shape[1])) if W is not None else None
    for k in range(T):
        q[k], qd[k] = sim.qpos[qadr], sim.qvel[vadr]
        if k:
            act[k] = sim.act[actadr]
        if k == T - 1:
            u[k], res[k] = u[k - 1], res[k - 1]
            if coef is not None:
                coef[k] = coef[k - 1]
            break
        acc = qdd_mid[k] + kv * (qd_ref[k] - qd[k]) + kp * (qs[k] - q[k])
        probe.qpos[:], probe.qvel[:] = sim.qpos, sim.qvel
        probe.qacc[:] = 0.0
        probe.qacc[vadr] = acc
        mujoco.mj_inverse(model, probe)
        tau = probe.qfrc_inverse[vadr].copy()
        A, c0 = SO.torque_map(model, probe, act_ids, vadr)
        if k == 0:  # the simulation starts with activations settled at u_0: a = u
            x = _solve(A, c0, tau, wvec, W, upper, np.ones(len(names)), np.zeros(len(names)))
        else:
            up = u[k - 1] > act[k]
            for _ in range(2):  # the activation direction decides the time constant
                alpha = _response(act[k], up, prm, model.opt.timestep, n_sub)
                x = _solve(A, c0, tau, wvec, W, upper, alpha, act[k])
                uk = np.clip(W @ x, 0.0, 1.0) if W is not None else x
                if np.array_equal(uk > act[k], up):
                    break
                up = uk > act[k]
        u[k] = np.clip(W @ x, 0.0, 1.0) if W is not None else x
        if coef is not None:
            coef[k] = x
        if k == 0:
            act[0] = u[0]
            sim.act[actadr] = u[0]
        _, mean_act = SO.step_activation(u[k], act[k], prm, model.opt.timestep, n_sub)
        res[k] = tau - (A @ mean_act + c0)
        sim.ctrl[act_ids] = u[k]
        for _ in range(n_sub):
            mujoco.mj_step(model, sim)
        if progress is not None and k % 20 == 0:
            progress(k / (T - 1), f"computed muscle control: sample {k} of {T}")
        if not np.all(np.isfinite(sim.qpos)):
            raise SynergistError(f"computed muscle control: the simulation diverged at t = {k * h:.3f} s")
    return CMCResult(muscles=names, joints=joints, u=u, act=act, q=q, qd=qd, residual=res,
                     r2=_r2(q, qs, joints), c=coef, seconds=time.perf_counter() - t0, omega_hz=float(omega_hz))
