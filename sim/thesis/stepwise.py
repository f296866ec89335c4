"""The thesis's coefficient optimisation (4.4, Eq 4.9-4.13), for comparison (bpy-free).

Per control interval of 1 / rate_hz (10 ms at 100 Hz), from the current simulated state,
choose c(t_{n-1}) in [0, 1]^N minimising (Eq 4.9)

    sum_b w_b |q_b(t_n) - q*_b(t_n)|      (w_b = 1 in the thesis)

by simulating that one interval, keep the chosen c and its end state, and go on. The search
per interval is a bounded compass (pattern) search, a local method like the thesis's
fmincon, started at the initial curve's value c_init(t_{n-1}) (``start="initial"``, as
fmincon would be) or at the previous interval's choice (``start="previous"``): all 2N moves
c +- s e_i are simulated at once in one ``mujoco.rollout`` call; s halves when no move
improves, from ``step0`` down to ``step_tol``. Derivative-free, as the L1 objective asks, and
deterministic.

The thesis's character had no activation dynamics in the loop: the coefficients drove the
muscle activations directly, and the activation dynamics were applied after the fact as the
filter of Eq 4.10 (its own limitation, 4.6). ``direct=True`` (default) reproduces that: each
interval starts with the muscle activations set to a = W c (held over the interval), so
MuJoCo's activation dynamics play no part. (With ``direct=False`` the search drives MuJoCo's
first-order activation dynamics instead; one-step-ahead control of that relative-degree-3
system is unstable, and the search diverges: see the report of bench/optimise.py.)

Then each optimised c_i is filtered with Eq 4.10 (``sim/activation.py``: exact ZOH
discretisation at T_e = 1 / rate_hz, divided by its static gain, Eq 4.11-4.13; the filter
starts settled at the first value), and the throw is simulated again with the filtered
curves in the same mode: that is the thesis's "after c_i optimisation + filter" motion
(Table 4.2). ``r2_after_mujoco`` is the same filtered curves driven through MuJoCo's
activation dynamics (the simulation the keyframe method uses).
"""

import time
from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy.interpolate import PchipInterpolator

from ...errors import Cancelled, SynergistError
from .. import activation
from . import simulate as S
from .description import DOFS
from .optimise import r2_at
from .sensitivity import ArmRollout


@dataclass
class StepResult:
    """Result of :func:`optimise_stepwise`. C arrays N x T, q arrays T x 3 (rad)."""

    C_raw: np.ndarray        # per-step optimised coefficients, before the filter
    C: np.ndarray            # after the Eq 4.10-4.13 filter
    q_raw: np.ndarray        # the motion of the per-interval search itself (before the filter)
    q: np.ndarray            # the motion re-simulated with the filtered C
    r2_before: dict          # initial C, at the target frames
    r2_raw: dict             # per-step optimised, before the filter
    r2_after: dict           # after optimisation + filter (Table 4.2)
    seconds: float
    evaluations: int         # one-interval simulations
    seed: int
    cancelled: bool = False  # always False: a cancelled run raises errors.Cancelled
    r2_after_mujoco: dict = field(default_factory=dict)  # filtered C through MuJoCo's act. dynamics
    direct: bool = True


def dense_targets(target_idx, target_q, n_frames):
    """Target angles at every frame (T x 3) rad: PCHIP through the keyed frames, constant
    outside them (dense targets pass through unchanged)."""
    idx = np.asarray(target_idx, dtype=float)
    tq = np.asarray(target_q, dtype=float)
    if idx.size == n_frames and np.array_equal(idx, np.arange(n_frames)):
        return tq.copy()
    if idx.size < 2:
        raise SynergistError("stepwise: at least 2 target frames are needed")
    x = np.clip(np.arange(n_frames, dtype=float), idx[0], idx[-1])
    return PchipInterpolator(idx, tq, axis=0)(x)


def optimise_stepwise(model, W, C_init, target_idx, target_q, rate_hz=100.0, weights=None,
                      dofs=DOFS, step_tol=1e-3, q0=None, qd0=None, threads=2, progress=None,
                      cancel=None, seed=0, tau_act=activation.TAU_ACT_S,
                      tau_ne=activation.TAU_NE_S, direct=True, start="initial", step0=0.25):
    """Eq 4.9 per interval, then the Eq 4.10-4.13 filter.

    ``W`` (6 x N) fixed; ``C_init`` (N x T) the initial coefficients (their first column sets
    the settled start and the first search point); ``target_idx`` (M,) frames and
    ``target_q`` (M x 3) rad (interpolated to every frame by :func:`dense_targets`);
    ``weights`` per DoF; ``step_tol`` smallest search step; ``tau_act``, ``tau_ne`` (s) of the
    filter; ``q0``/``qd0`` as in :func:`sim.thesis.optimise.optimise_keys`; ``direct``, ``start``,
    ``step0``: see the module doc; ``progress(fraction, msg)``; ``cancel() -> bool`` checked
    every interval: when it returns True, ``errors.Cancelled`` is raised. Deterministic;
    ``seed`` is recorded only.
    """
    t0 = time.perf_counter()
    C_init = np.asarray(C_init, dtype=float)
    W = np.asarray(W, dtype=float)
    if C_init.ndim != 2 or C_init.shape[1] < 2:
        raise SynergistError(f"stepwise: C_init shape {C_init.shape} is not N x T with T >= 2")
    if W.ndim != 2:
        raise SynergistError(f"stepwise: W shape {W.shape} must be 6 x N (time-invariant)")
    N, T = C_init.shape
    S.activations_from_synergies(W, C_init)  # shape check
    idx = np.asarray(target_idx)
    tq = np.asarray(target_q, dtype=float)
    if idx.ndim != 1 or tq.shape != (idx.size, len(DOFS)) or idx.min() < 0 or idx.max() >= T:
        raise SynergistError(f"stepwise: targets {idx.shape} / {tq.shape} must be M frames in "
                             f"[0, {T}) and M x 3 angles (rad)")
    w = np.ones(len(DOFS)) if weights is None else np.asarray(
        [weights.get(d, 1.0) for d in DOFS] if isinstance(weights, dict) else weights, dtype=float)
    w = w * np.array([d in dofs for d in DOFS])
    if start not in ("initial", "previous"):
        raise SynergistError(f"stepwise: start = {start!r} must be 'initial' or 'previous'")
    if not (step0 > 0 and step_tol > 0):
        raise SynergistError(f"stepwise: step0 {step0!r} and step_tol {step_tol!r} must be > 0")
    q_des = dense_targets(idx, tq, T)
    if q0 is None and 0 in idx:
        q0 = tq[int(np.flatnonzero(idx == 0)[0])]  # start at rest in the keyed first pose
    sim = ArmRollout(model, rate_hz, q0, qd0, threads=1)
    info, n_sub = sim.info, sim.n_sub
    data = mujoco.MjData(model)
    pool = S.rollout_pool(0)  # 2N + 1 short rollouts: the calling thread is fastest

    state = sim.initial_state(S.activations_from_synergies(W, C_init[:, :1]))[0]
    c = np.clip(C_init[:, 0].copy(), 0.0, 1.0)
    C_raw = np.empty((N, T))
    q_step = np.empty((T, 3))  # the motion seen by the per-interval search
    q_step[0] = state[info["qadr"]]
    evaluations = 0
    moves = np.concatenate([np.eye(N), -np.eye(N)])  # 2N x N

    def interval(state, cands):
        """End states (B x nstate) of one interval from ``state`` for coefficients (B x N)."""
        u = np.clip(cands @ W.T, 0.0, 1.0)                        # B x 6
        ctrl = np.zeros((len(cands), n_sub, model.nu))
        ctrl[:, :, info["muscles"]] = u[:, None, :]
        out = np.empty((len(cands), n_sub, info["nstate"]))
        first = np.repeat(state[None], len(cands), 0)
        if direct:
            first[:, info["act_state"]] = u
        pool.rollout([model] * len(cands), [data], first, ctrl,
                     nstep=n_sub, state=out, skip_checks=True)
        return out[:, -1]

    def simulate_candidates(cands):
        end = interval(state, cands)
        return np.abs(end[:, info["qadr"]] - q_des[n]) @ w, end

    def resimulate(C):
        """q (T x 3) of C (N x T) driven interval by interval in the search's mode."""
        st = sim.initial_state(S.activations_from_synergies(W, C[:, :1]))[0]
        q = np.empty((T, 3))
        q[0] = st[info["qadr"]]
        for k in range(1, T):
            st = interval(st, C[:, k - 1][None])[0]
            q[k] = st[info["qadr"]]
        return q

    for n in range(1, T):
        if cancel is not None and cancel():
            raise Cancelled()
        if start == "initial":
            c = np.clip(C_init[:, n - 1], 0.0, 1.0)
        cost, end = simulate_candidates(c[None])
        best, best_end = cost[0], end[0]
        evaluations += 1
        s = step0
        while s >= step_tol:
            cands = np.clip(c[None] + s * moves, 0.0, 1.0)
            cost, end = simulate_candidates(cands)
            evaluations += len(cands)
            k = int(np.argmin(cost))
            if cost[k] < best:
                best, best_end, c = cost[k], end[k], cands[k]
            else:
                s *= 0.5
        C_raw[:, n - 1] = c
        state = best_end
        q_step[n] = state[info["qadr"]]
        if progress is not None and (n % 20 == 0 or n == T - 1):
            progress(n / (T - 1), f"interval {n} of {T - 1}: |error| {best:.3g} rad")
    C_raw[:, T - 1] = C_raw[:, T - 2]  # the last sample drives nothing (ZOH of T - 1 intervals)

    coeffs = activation.filter_coefficients(tau_act, tau_ne, 1.0 / rate_hz)
    C_new = np.clip(activation.apply_filter(C_raw, coeffs, axis=1, initial="steady"), 0.0, 1.0)
    q_init, q_new = resimulate(C_init), resimulate(C_new)
    q_mujoco = sim.angles(sim.run(S.activations_from_synergies(W, C_new)[None])[0])
    dofs = tuple(d for d in DOFS if d in dofs)
    return StepResult(C_raw=C_raw, C=C_new, q_raw=q_step, q=q_new,
                      r2_before=r2_at(q_init, idx, tq, dofs), r2_raw=r2_at(q_step, idx, tq, dofs),
                      r2_after=r2_at(q_new, idx, tq, dofs), seconds=time.perf_counter() - t0,
                      evaluations=evaluations, seed=int(seed),
                      r2_after_mujoco=r2_at(q_mujoco, idx, tq, dofs), direct=bool(direct))


__all__ = ["StepResult", "optimise_stepwise", "dense_targets", "Cancelled"]
