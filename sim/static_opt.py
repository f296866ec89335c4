"""Static optimisation: muscle activations from inverse-dynamics torques (bpy-free).

At each frame the muscles' joint torques are affine in their activations a (MuJoCo's muscle
force is gain(l, v) a + bias(l), with force-length-velocity in the gain and the passive force
in the bias, and the torque is the moment-arm matrix times the force):

    tau_muscle(a) = R(q)^T (g(q, qd) * a + b(q, qd)) = A a + c

with R the actuator moment (``data.actuator_moment``), g, b read off MuJoCo's own actuation
at the state (``mj_fwdActuation`` with act = 0 and act = 1), so any MuJoCo muscle model
(the thesis arm's or MyoArm's) is handled the same way. Per frame, bounded least squares
(``scipy.optimize.lsq_linear``):

    minimise  w^2 ||A a + c - tau_ID||^2 + ||a||^2,   0 <= a <= 1

i.e. the torque equations weighted by ``w`` (1/N m; default 100: a torque error of 0.01 N m
weighs as much as a whole unit activation) and the sum of squared activations (the classic
criterion of static optimisation). The torque left over, tau_ID - (A a + c), is the residual
torque per DoF (N m), reported.

With ``W`` (muscles x N synergies) the unknowns are the synergy coefficients c in [0, 1] instead
(a = W c; the "synergy-space" static optimisation used by ``sim/cmc.py``).

:func:`excitations_from_activations` inverts MuJoCo's first-order activation dynamics
(Millard et al. 2013, ``mju_muscleDynamics``) over the held control interval, so that a
forward simulation reaches the optimised activations.
"""

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.optimize import lsq_linear

from ..errors import SynergistError
from .thesis.description import MUSCLES
from .inverse import joint_addresses

TORQUE_WEIGHT = 100.0  # 1/N m, weight of the torque equations against sum a^2


@dataclass
class StaticResult:
    """Static optimisation of a clip: a (T x nm) activations in [0, 1] (or c (T x N) with
    ``W``), residual (T x ndof) N m = tau_ID - tau_muscle, tau_muscle (T x ndof) N m."""

    muscles: list
    joints: list
    a: np.ndarray
    residual: np.ndarray
    tau_muscle: np.ndarray
    tau_id: np.ndarray
    c: np.ndarray = None
    seconds: float = 0.0

    def residual_summary(self):
        """{joint: {"rms_Nm", "max_abs_Nm", "rms_id_Nm"}}: residual torque against the ID torque."""
        out = {}
        for j, name in enumerate(self.joints):
            out[name] = {"rms_Nm": float(np.sqrt(np.mean(self.residual[:, j] ** 2))),
                         "max_abs_Nm": float(np.max(np.abs(self.residual[:, j]))),
                         "rms_id_Nm": float(np.sqrt(np.mean(self.tau_id[:, j] ** 2)))}
        return out


def muscle_actuators(model, muscles=None):
    """Actuator ids of ``muscles`` (names; default: m1..m6 if the model has them, else every
    actuator with MuJoCo muscle dynamics or gain)."""
    if muscles is None:
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in MUSCLES]
        if min(ids) >= 0:
            return np.array(ids, dtype=int), list(MUSCLES)
        ids = [a for a in range(model.nu) if int(model.actuator_dyntype[a]) == int(mujoco.mjtDyn.mjDYN_MUSCLE)
               or int(model.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_MUSCLE)]
        if not ids:
            raise SynergistError("static optimisation: the model has no muscle actuators")
        return np.array(ids, dtype=int), [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in ids]
    ids = []
    for n in muscles:
        a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n)
        if a < 0:
            raise SynergistError(f"static optimisation: the model has no actuator {n!r}")
        ids.append(a)
    return np.array(ids, dtype=int), list(muscles)


def moment_matrix(model, data):
    """Dense actuator moment arms (nu x nv) at the state of ``data`` (after mj_fwdPosition)."""
    R = np.zeros((model.nu, model.nv))
    mujoco.mju_sparse2dense(R, data.actuator_moment, data.moment_rownnz, data.moment_rowadr, data.moment_colind)
    return R


def torque_map(model, data, act_ids, vadr):
    """(A (ndof x nm), c (ndof,)) with joint torque = A a + c at the state in ``data``.

    ``data`` holds qpos / qvel (and the other actuators' act / ctrl); it is left with the
    muscle activations zeroed. ``act_ids`` muscle actuator ids, ``vadr`` dof addresses."""
    mujoco.mj_fwdPosition(model, data)
    mujoco.mj_fwdVelocity(model, data)
    R = moment_matrix(model, data)[np.ix_(act_ids, vadr)]          # nm x ndof
    actadr = model.actuator_actadr[act_ids]
    dyn, direct = actadr[actadr >= 0], act_ids[actadr < 0]  # activation states / plain controls

    def force(level):
        data.act[dyn] = level
        data.ctrl[direct] = level
        mujoco.mj_fwdActuation(model, data)
        return data.actuator_force[act_ids].copy()

    bias = force(0.0)
    gain = force(1.0) - bias
    return R.T * gain[None, :], R.T @ bias


def solve_frame(A, c, tau, weight=TORQUE_WEIGHT, W=None, upper=None):
    """One frame: activations (nm,) (or coefficients (N,) with ``W``) minimising
    weight^2 ||A a + c - tau||^2 + ||a||^2 with a in [0, 1] (c in [0, upper], default [0, 1])."""
    M = A if W is None else A @ W
    n = M.shape[1]
    hi = np.ones(n) if upper is None else upper
    lhs = np.vstack([weight * M, np.eye(n)])
    rhs = np.concatenate([weight * (tau - c), np.zeros(n)])
    sol = lsq_linear(lhs, rhs, bounds=(np.zeros(n), hi), method="bvls", tol=1e-12)
    if not np.all(np.isfinite(sol.x)):  # bvls on an ill-conditioned frame: the robust solver
        sol = lsq_linear(lhs, rhs, bounds=(np.zeros(n), hi), method="trf", tol=1e-10)
    if not np.all(np.isfinite(sol.x)):
        raise SynergistError("static optimisation: the bounded least squares gave non-finite activations "
                             f"(torque equations of norm {np.linalg.norm(rhs):.3g})")
    return np.clip(sol.x, 0.0, hi)


def torque_maps(model, inv, muscles=None):
    """Per-frame torque maps of the clip ``inv``: (A (T x ndof x nm), c (T x ndof)) with the
    muscle torque at frame k = A[k] a + c[k] (N m) at the recorded state; also the muscle names."""
    act_ids, names = muscle_actuators(model, muscles)
    qadr, vadr = joint_addresses(model, inv.joints)
    kin = list(inv.kinematic)
    kadr, kvadr = joint_addresses(model, kin)
    data = mujoco.MjData(model)
    T = inv.q.shape[0]
    A = np.empty((T, len(inv.joints), len(names)))
    c = np.empty((T, len(inv.joints)))
    for k in range(T):
        data.qpos[:] = model.qpos0
        data.qvel[:] = 0.0
        data.qpos[qadr], data.qvel[vadr] = inv.q[k], inv.qd[k]
        for name, qa, va in zip(kin, kadr, kvadr):
            data.qpos[qa], data.qvel[va] = inv.kinematic[name][0][k], inv.kinematic[name][1][k]
        A[k], c[k] = torque_map(model, data, act_ids, vadr)
    return A, c, names


def strength_factors(maps, tau, percentile=100.0, margin=1.2):
    """Per joint, the factor by which the muscles crossing it must be made stronger (F0, and
    with it the passive force, scaled alike) so that full activation of the muscles pulling
    the right way covers the inverse-dynamics torque ``tau`` (T x ndof, N m) at the
    ``percentile`` of the frames, times ``margin``. Returns (ndof,) factors (1 where enough)."""
    A, c, _ = maps
    tau = np.asarray(tau, dtype=float)
    hi = c + np.clip(A, 0.0, None).sum(axis=2)   # most positive torque (N m), all pulling that way at a = 1
    lo = c + np.clip(A, None, 0.0).sum(axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        need = np.where(tau > 0, tau / np.where(hi > 1e-9, hi, np.nan), tau / np.where(lo < -1e-9, lo, np.nan))
    need = np.where(np.isfinite(need), need, 0.0)
    return np.maximum(np.percentile(need, percentile, axis=0) * margin, 1.0)


def _check_W(W, nm, what):
    W = np.asarray(W, dtype=float)
    if W.ndim != 2 or W.shape[0] != nm or np.any(W < 0) or not np.all(np.isfinite(W)):
        raise SynergistError(f"{what}: W of shape {W.shape} is not a non-negative {nm} x N matrix")
    return W


def static_optimisation(model, inv, muscles=None, weight=TORQUE_WEIGHT, W=None, maps=None):
    """Per-frame static optimisation of the clip ``inv`` (a :class:`sim.inverse.InverseResult`
    of ``model``). ``muscles`` actuator names (default: see :func:`muscle_actuators`);
    ``weight`` (1/N m) of the torque equations; ``W`` optional (nm x N) synergy weights;
    ``maps`` optional output of :func:`torque_maps`. Returns a :class:`StaticResult`."""
    import time

    t0 = time.perf_counter()
    if not (np.isfinite(weight) and weight > 0):
        raise SynergistError(f"static optimisation: weight = {weight!r} must be > 0")
    A, c, names = maps if maps is not None else torque_maps(model, inv, muscles)
    upper = None
    if W is not None:
        W = _check_W(W, len(names), "static optimisation")
        upper = np.ones(W.shape[1])  # c_i in [0, 1], the F-curve range of the synergy controls
    T = inv.q.shape[0]
    a = np.empty((T, len(names)))
    coef = np.empty((T, W.shape[1])) if W is not None else None
    tau_m = np.empty((T, len(inv.joints)))
    for k in range(T):
        x = solve_frame(A[k], c[k], inv.tau[k], weight, W, upper)
        if W is not None:
            coef[k] = x
            a[k] = np.clip(W @ x, 0.0, 1.0)
        else:
            a[k] = x
        tau_m[k] = A[k] @ a[k] + c[k]
    return StaticResult(muscles=names, joints=list(inv.joints), a=a, residual=inv.tau - tau_m,
                        tau_muscle=tau_m, tau_id=inv.tau.copy(), c=coef,
                        seconds=time.perf_counter() - t0)


def box_qp(Q, p, x0, lo, hi, sweeps=200, tol=1e-10):
    """Minimise x^T Q x / 2 - p^T x subject to lo <= x <= hi for a batch of small problems:
    Q (B x n x n) symmetric positive semi-definite, p (B x n), start x0 (B x n); exact
    coordinate descent (one coordinate at a time, clipped), vectorised over the batch,
    until no coordinate moves more than ``tol`` or ``sweeps`` sweeps. Returns x (B x n)."""
    x = np.clip(np.array(x0, dtype=float), lo, hi)
    diag = np.maximum(np.einsum("bii->bi", Q), 1e-300)
    for _ in range(sweeps):
        move = 0.0
        for i in range(x.shape[1]):
            g = np.einsum("bj,bj->b", Q[:, i, :], x) - p[:, i]
            new = np.clip(x[:, i] - g / diag[:, i], lo, hi)
            move = max(move, float(np.max(np.abs(new - x[:, i]))))
            x[:, i] = new
        if move <= tol:
            break
    return x


def synergy_static_optimisation(maps, tau, W0, C0, effort=1e-3, iters=30, tol=1e-5):
    """Synergies consistent with the torques: W (nm x N) >= 0 and C (N x T) >= 0 minimising

        sum_k || (A_k W c_k + c0_k - tau_k) / s ||^2 + effort sum_k ||W c_k||^2

    (s the RMS inverse-dynamics torque per DoF, so every DoF counts alike) by alternating
    bounded least squares: for every c_k given W (a batched box-constrained QP, :func:`box_qp`),
    and for all of W at once given C (``lsq_linear``) (the torque is linear in vec W). Starts from W0, C0 (e.g. NMF of the static
    optimisation's activations); W columns are kept at unit L2 norm. ``maps`` from
    :func:`torque_maps`; ``tau`` (T x ndof) N m. Returns (W, C, history of the objective)."""
    A, c0, _ = maps
    tau = np.asarray(tau, dtype=float)
    T, nd, nm = A.shape
    W = _check_W(W0, nm, "synergy static optimisation").copy()
    C = np.maximum(np.asarray(C0, dtype=float), 0.0).copy()
    N = W.shape[1]
    if C.shape != (N, T):
        raise SynergistError(f"synergy static optimisation: C0 of shape {C.shape} is not {N} x {T}")
    s = np.maximum(np.sqrt(np.mean(tau ** 2, axis=0)), 1e-6)
    As = A / s[None, :, None]
    rhs = (tau - c0) / s[None, :]
    lam = np.sqrt(effort)
    hist = []

    def objective(W, C):
        r = np.einsum("tdm,mn,nt->td", As, W, C) - rhs
        return float(np.sum(r ** 2) + effort * np.sum((W @ C) ** 2))

    for _ in range(iters):
        # c_k given W, all frames at once: box-constrained QP by exact coordinate descent
        M = np.einsum("tdm,mn->tdn", As, W)                                # T x nd x N
        Q = np.einsum("tdn,tdp->tnp", M, M) + effort * (W.T @ W)[None]     # T x N x N
        p = np.einsum("tdn,td->tn", M, rhs)                                 # T x N
        C = box_qp(Q, p, C.T, 0.0, 1.0).T
        # vec W given C (row-major W[m, n] -> m * N + n)
        rows = np.einsum("tdm,nt->tdmn", As, C).reshape(T * nd, nm * N)
        eff = np.einsum("nt,mp->tmpn", C, np.eye(nm)).reshape(T * nm, nm * N)
        lhs = np.vstack([rows, lam * eff])
        b = np.concatenate([rhs.ravel(), np.zeros(T * nm)])
        W = lsq_linear(lhs, b, bounds=(0.0, np.inf), method="trf", tol=1e-10).x.reshape(nm, N)
        norm = np.maximum(np.linalg.norm(W, axis=0), 1e-12)
        W, C = W / norm, C * norm[:, None]
        hist.append(objective(W, C))
        if len(hist) > 1 and hist[-2] - hist[-1] <= tol * max(hist[-2], 1e-12):
            break
    return W, C, hist


# --- activation dynamics ------------------------------------------------------------------
def _muscle_tau(u, act, prm):
    """MuJoCo's activation time constant (s) for excitation u and activation act (arrays),
    prm = (tau_act, tau_deact, tausmooth) per muscle (as ``mju_muscleDynamics``)."""
    t_act = prm[:, 0] * (0.5 + 1.5 * act)
    t_deact = prm[:, 1] / (0.5 + 1.5 * act)
    width = prm[:, 2]
    du = u - act
    hard = np.where(du > 0, t_act, t_deact)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.clip(du / np.where(width > 0, width, 1.0) + 0.5, 0.0, 1.0)
    s = x * x * x * (3 * x * (2 * x - 5) + 10)  # quintic sigmoid, as mju_sigmoid
    smooth = t_deact + (t_act - t_deact) * s
    return np.where(width > 0, smooth, hard)


def step_activation(u, act, prm, dt, n):
    """Activations after ``n`` Euler steps of ``dt`` s with excitation ``u`` held (MuJoCo's
    integration of muscle activation, clamped to [0, 1]); also their mean over the steps
    (the activations the forces of those steps use)."""
    total = np.zeros_like(act)
    for _ in range(n):
        total += act
        act = np.clip(act + dt * (u - act) / np.maximum(_muscle_tau(u, act, prm), 1e-10), 0.0, 1.0)
    return act, total / n


def activation_params(model, act_ids):
    """(nm x 3) tau_act, tau_deact (s), tausmooth of the muscle actuators ``act_ids``."""
    return np.asarray(model.actuator_dynprm[act_ids, :3], dtype=float)


def excitation_for(act, target, prm, dt, n, mean=False, iters=40):
    """Excitations u in [0, 1] (held for ``n`` steps of ``dt`` s from activation ``act``) that
    bring the activation (``mean=False``: at the end; ``True``: its mean over the steps) to
    ``target``, by bisection (the map is monotone in u); clipped where unreachable."""
    lo, hi = np.zeros_like(act), np.ones_like(act)
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        end, avg = step_activation(mid, act, prm, dt, n)
        low = (avg if mean else end) < target
        lo, hi = np.where(low, mid, lo), np.where(low, hi, mid)
    return 0.5 * (lo + hi)


def excitations_from_activations(model, a, rate_hz=100.0, muscles=None):
    """Excitations u (T x nm) whose forward simulation (held over each 1/rate_hz interval,
    activation starting settled at u[0] = a[0]) passes through the activations ``a`` (T x nm)
    at the samples, as far as [0, 1] allows."""
    act_ids, _ = muscle_actuators(model, muscles)
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[1] != len(act_ids):
        raise SynergistError(f"excitations: activations of shape {a.shape} are not T x {len(act_ids)}")
    prm = activation_params(model, act_ids)
    dt = model.opt.timestep
    n = int(round(1.0 / (rate_hz * dt)))
    u = np.empty_like(a)
    u[0] = act = np.clip(a[0], 0.0, 1.0)  # the first interval starts settled at u[0] = a[0]
    act, _ = step_activation(u[0], act, prm, dt, n)
    for k in range(1, a.shape[0] - 1):
        u[k] = excitation_for(act, np.clip(a[k + 1], 0.0, 1.0), prm, dt, n)
        act, _ = step_activation(u[k], act, prm, dt, n)
    u[-1] = u[-2]
    return u
