"""Keyframe re-optimisation of the c_i keys on MyoArm, all seven arm DoF (bpy-free).

The method of ``sim/thesis/optimise.py`` (the thesis's suggested fix, 4.6): the decision variables
are the key values of the coefficient curves c_i (PCHIP between keys, ``sim/keys.py``,
bounded to [0, 1]); W is fixed; a = W_model c + baseline through the muscle map. Objective
(least squares, as in ``sim/thesis/optimise.py``)::

    sum_b w_b / (M s_b^2) sum_{k in targets} (q_b(t_k) - q*_b(t_k))^2      (= sum_b w_b (1 - r^2_b))
  + reg_orig / (N T) sum (c - c_orig)^2 + reg_effort / (m T) sum a^2

over the 7 DoF of ``spec.DOFS`` with per-DoF weights w_b (a DoF with a constant target gets
weight 0). Solver: ``mujoco.minimize.least_squares`` with a Jacobian by forward differences
of whole rollouts, all perturbed keys in batched multithreaded ``mujoco.rollout`` calls; the
marching start's windows by ``sim.solver.trust_region`` (scipy's trust-region reflective: about
two trial rollouts per iteration where mujoco.minimize's Levenberg-Marquardt spent ten). Two
savings make it cheap:

- locality: a PCHIP key k moves the curve only from key k-2 on, so the perturbed throw is
  identical to the nominal one before that frame; the perturbations are sorted by that start
  frame and rolled out in ``groups`` batches, each from the nominal's state and solver warm
  start at its earliest start (``sim.resume`` checkpoints; 62 % of the full cost with 4
  groups, 53 % with 16, optimise_keys' default);
- Broyden: between fresh difference Jacobians (every ``refresh`` iterations), the Jacobian
  is updated by Broyden's rank-one rule from the step just taken (``solver.Broyden``, no
  rollouts); the march's windows likewise (``march_refresh``).

Why not the tangent-linear propagation of ``sim/thesis/sensitivity.py`` (mjd_transitionFD-style
linearisation of the sample map)? Its cost is about nx + nu' + 1 one-interval rollouts per
sample interval, i.e. nx + nu' + 1 throws with nx = nq + nv + na = 60 for the locked-girdle,
hand-less MyoArm (100+ with the girdle and hand muscles): more than the 2 x ~20 keys + 1
throws of differences over the keys, so the difference Jacobian is the cheaper one here.

Deterministic: no random numbers; the seed is only recorded.
"""

import time
from dataclasses import dataclass

import mujoco.minimize as mjmin
import numpy as np

from ...analysis import metrics
from ...errors import Cancelled, SynergistError
from .. import keys as K
from .. import lm, rollout, solver
from ..results import OptResult
from . import simulate as MS
from .spec import DOFS

REG_ORIG = 1e-2
REG_EFFORT = 1e-4
# A DoF's residuals are divided by its target's standard deviation, but by no less than this
# (2 deg): a DoF that barely moves (an arm hanging still) is then judged by its error in
# degrees rather than by an r^2 whose denominator is near zero and would outweigh the rest.
MIN_SPREAD_RAD = float(np.radians(2.0))
FD_STEP = 1e-3
# The solvers (optimise_keys' ``method`` for the global solve, ``march_method`` for the march's
# windows): "lm", mujoco.minimize's Levenberg-Marquardt with its default regulariser step 10^0.1
# (without a Jacobian: its own forward differences); "trust-region", ``solver.trust_region``.
# Measured on bench/myoarm.py's real clip: the trust region's march takes 144 rollout calls where
# the LM's took 582 (528 of them rejected trial points), to a lower objective (12.35 vs 12.94). For
# the global solve the LM stays: on the shared pitches' refinement (no march) the trust region
# stopped at score 5.2 where the LM's finer regulariser ladder reached 1.4 (000870).
METHODS = ("trust-region", "lm")
LM_MU_FACTOR = 10.0 ** 0.1


def _solve(method, x0, residual, bounds, jacobian, max_iter, iter_callback=None, mu_min=None, mu_factor=LM_MU_FACTOR,
           ahead=1):
    """One bounded least-squares solve by ``method`` (METHODS); ``jacobian`` None: mujoco.minimize's
    own forward differences (step FD_STEP; "lm" only); ``mu_min`` the LM's smallest nonzero
    regulariser (None: mujoco.minimize's 1e-6) and ``mu_factor`` its step per rejected point;
    ``ahead`` > 1 with a Jacobian: ``sim.lm`` (mujoco.minimize's iterates, that many trial
    points per residual call, rolled out side by side). Returns x."""
    if method == "trust-region":
        return solver.trust_region(x0, residual, bounds, jacobian, max_iter, iter_callback)[0]
    if jacobian is not None and ahead > 1:
        return lm.least_squares(x0, residual, bounds, jacobian, mu_min=1e-6 if mu_min is None else mu_min,
                                mu_factor=mu_factor, xtol=1e-6, gtol=1e-10, max_iter=max_iter,
                                iter_callback=iter_callback, ahead=ahead)[0]
    return mjmin.least_squares(x0, residual, bounds=bounds, jacobian=jacobian, mu_factor=mu_factor, eps=FD_STEP,
                               mu_min=1e-6 if mu_min is None else mu_min,
                               max_iter=max_iter, verbose=mjmin.Verbosity.SILENT, iter_callback=iter_callback,
                               xtol=1e-6, gtol=1e-10)[0]


_POOLS = {}


def _lanes(n):
    """The thread pool of ``n`` workers that rolls the LM's trial points out side by side (created once)."""
    if n not in _POOLS:
        from concurrent.futures import ThreadPoolExecutor

        _POOLS[n] = ThreadPoolExecutor(max_workers=n, thread_name_prefix="synergist-lane")
    return _POOLS[n]


def r2_at(q, idx, tq):
    """r^2 per DoF (``analysis.metrics.r2``) of q (T x 7) at the target frames ``idx`` against
    ``tq`` (len(idx) x 7)."""
    return metrics.r2_columns(np.asarray(q, dtype=float)[np.asarray(idx)], tq, DOFS)


class KeyProblem:
    """The least-squares problem of :func:`optimise_keys` (exposed for tests and the bench)."""

    def __init__(self, model, mmap, W, key_frames, key_values, target_idx, target_q, rate_hz=100.0,
                 n_frames=None, weights=None, reg_orig=REG_ORIG, reg_effort=REG_EFFORT, C_orig=None,
                 q0=None, base=None, threads=2, groups=4, cancel=None, c_max=None):
        v = np.atleast_2d(np.asarray(key_values, dtype=float))
        N, nk = v.shape
        f = np.broadcast_to(np.asarray(key_frames, dtype=float), (N, nk)).copy() if np.ndim(key_frames) == 1 \
            else np.asarray(key_frames, dtype=float)
        if f.shape != (N, nk):
            raise SynergistError(f"myoarm optimise: key_frames {np.shape(key_frames)} do not match key_values {v.shape}")
        for i in range(N):
            K._check_keys(f[i], v[i])
        idx = np.asarray(target_idx)
        if idx.ndim != 1 or idx.size < 2 or not np.issubdtype(idx.dtype, np.integer):
            raise SynergistError("myoarm optimise: target_idx must be a 1-D array of at least 2 integer frames")
        tq = np.asarray(target_q, dtype=float)
        if tq.shape != (idx.size, len(DOFS)) or not np.all(np.isfinite(tq)):
            raise SynergistError(f"myoarm optimise: target_q {tq.shape} must be {idx.size} x {len(DOFS)} finite rad")
        T = int(n_frames) if n_frames is not None else int(max(idx.max(), f.max()) + 1)
        if idx.min() < 0 or idx.max() >= T:
            raise SynergistError(f"myoarm optimise: target frames [{idx.min()}, {idx.max()}] outside {T} frames")
        if base is not None and base.n_frames != T:
            raise SynergistError(f"myoarm optimise: the trunk has {base.n_frames} frames, the throw {T}")
        w = weights or {}
        bad = set(w) - set(DOFS)
        if bad:
            raise SynergistError(f"myoarm optimise: unknown DoF {sorted(bad)[0]!r} in the weights "
                                 f"(choose from {', '.join(DOFS)})")
        wv = np.array([float(w.get(d, 1.0)) for d in DOFS])
        if np.any(wv < 0) or not np.all(np.isfinite(wv)):
            raise SynergistError(f"myoarm optimise: weights {w!r} must be >= 0")
        spread = tq.std(axis=0)
        wv[spread < 1e-9] = 0.0
        self.weights = dict(zip(DOFS, wv.tolist()))
        self.model, self.mmap, self.W = model, mmap, np.asarray(W, dtype=float)
        self.rate_hz, self.T, self.N, self.K = float(rate_hz), T, N, nk
        cm = np.ones(N) if c_max is None else np.broadcast_to(np.asarray(c_max, dtype=float), (N,)).copy()
        if not np.all(np.isfinite(cm)) or np.any(cm < 1.0):
            raise SynergistError(f"myoarm optimise: c_max {cm.tolist()} must be finite and >= 1")
        self.c_max = cm
        self.frames, self.values0 = f, np.clip(v, 0.0, cm[:, None])
        self.idx, self.tq = idx.astype(int), tq
        self.t_frames = np.arange(T, dtype=float)
        self.C_orig = self.curves(self.values0) if C_orig is None else np.asarray(C_orig, dtype=float)
        if self.C_orig.shape != (N, T):
            raise SynergistError(f"myoarm optimise: C_orig {self.C_orig.shape} is not {N} x {T}")
        self.row = np.sqrt(wv / idx.size) / np.maximum(spread, MIN_SPREAD_RAD)
        self.s_orig = np.sqrt(reg_orig / (N * T))
        self.s_eff = np.sqrt(reg_effort / (len(mmap.muscles) * T))
        self.q0 = tq[int(np.flatnonzero(idx == 0)[0])] if q0 is None and 0 in idx else q0
        self.base, self.threads, self.groups, self.cancel = base, int(threads), max(1, int(groups)), cancel
        self.n_sub = MS.steps_per_sample(model, rate_hz)
        self.lower, self.upper = np.zeros(N * nk), np.repeat(cm, nk)
        self.rollouts = 0.0
        self._cache = {}
        # first frame each key can change: key k-2's frame (PCHIP slopes reach one key further)
        self.start = np.floor(f[:, np.maximum(np.arange(nk) - 2, 0)]).astype(int).ravel()
        self.start[np.repeat(np.arange(nk)[None] < 2, N, axis=0).ravel()] = 0

    def curves(self, values):
        return np.clip(np.vstack([K.curve_from_keys(self.frames[i], values[i], self.t_frames)
                                  for i in range(self.N)]), 0.0, self.c_max[:, None])

    def x0(self):
        return self.values0.ravel().copy()

    def _parts(self, x):
        v = np.asarray(x, dtype=float).reshape(self.N, self.K)
        C = self.curves(v)
        return v, C, self.mmap.excitations(self.W, C)

    def _parts_many(self, X):
        """:meth:`_parts` of the B columns of ``X`` (N K x B), each curve's B variants in one
        PCHIP (``sim.keys.curve_from_keys`` takes rows of key values): the same values."""
        V = np.asarray(X, dtype=float).T.reshape(-1, self.N, self.K)
        C = np.empty((V.shape[0], self.N, self.T))
        for i in range(self.N):
            C[:, i] = np.clip(K.curve_from_keys(self.frames[i], V[:, i], self.t_frames), 0.0, self.c_max[i])
        return [(V[b], C[b], self.mmap.excitations(self.W, C[b])) for b in range(V.shape[0])]

    def _residual(self, q, C, a):
        r_q = ((q[self.idx] - self.tq) * self.row).T.ravel()
        r_q = np.where(np.isfinite(r_q), r_q, 10.0)
        return np.concatenate([r_q, self.s_orig * (C - self.C_orig).ravel(), self.s_eff * a.ravel()])

    def evaluate(self, x):
        key = np.asarray(x, dtype=float).tobytes()
        if key not in self._cache:
            if self.cancel is not None and self.cancel():
                raise Cancelled()
            self.rollouts += 1
            self._cache = {key: self._throw(x)}
        return self._cache[key]

    def residual(self, X):
        X = np.asarray(X, dtype=float).reshape(self.N * self.K, -1)
        cols = [np.ascontiguousarray(X[:, b]) for b in range(X.shape[1])]
        if len(cols) > 1 and self.threads > 1:
            self._evaluate_side_by_side(cols)
        return np.stack([self.evaluate(c)["r"] for c in cols], axis=1)

    def _evaluate_side_by_side(self, cols):
        """:meth:`evaluate` of several points at once (the LM's trial points, ``sim.lm``), their
        throws in ``threads`` lanes of Python threads, each with its own MjData (the rollouts
        release the GIL; the same states as one by one). The cache then holds this batch's points
        (the accepted one among them), no earlier ones."""
        keys = [c.tobytes() for c in cols]
        todo = {k: c for k, c in zip(keys, cols) if k not in self._cache}
        if self.cancel is not None and self.cancel():
            raise Cancelled()
        lanes = min(rollout.threads_allowed(self.threads), len(todo))
        if lanes < 2:
            return
        datas = MS.info(self.model).data(lanes)
        items = list(todo.items())

        def lane(w):
            return [(k, self._throw(x, datas[w])) for k, x in items[w::lanes]]

        entries = {k: self._cache[k] for k in keys if k in self._cache}
        for part in _lanes(lanes).map(lane, range(lanes)):
            entries.update(part)
        self.rollouts += len(items)
        self._cache = entries

    def _throw(self, x, data=None):
        v, C, a = self._parts(x)
        run = MS.run_resumable(self.model, a, self.rate_hz, self.q0, None, self.base, data=data)
        q = run.states[:, 1 + MS.info(self.model).qadr]
        return {"v": v, "C": C, "a": a, "states": run.states, "run": run, "q": q, "r": self._residual(q, C, a)}

    def objective(self, x):
        r = self.evaluate(x)["r"]
        return float(r @ r)

    def fd_jacobian(self, x, h=FD_STEP):
        """Forward differences over the keys, locality-grouped batched rollouts."""
        ev = self.evaluate(x)
        if self.cancel is not None and self.cancel():
            raise Cancelled()
        n = self.N * self.K
        hx = np.where(x > 0.5 * self.upper, -h, h)
        order = np.argsort(self.start, kind="stable")
        inf = MS.info(self.model)
        J = np.empty((ev["r"].size, n))
        for g in np.array_split(order, min(self.groups, n)):
            if g.size == 0:
                continue
            s = int(self.start[g].min())
            X = np.repeat(x[:, None], g.size, axis=1)
            X[g, np.arange(g.size)] += hx[g]
            parts = self._parts_many(X)
            u = np.stack([p[2] for p in parts])
            if s == 0:
                q = MS.run(self.model, u, self.rate_hz, self.q0, None, self.base, threads=self.threads)[0]
            else:
                q = self._run_from(ev, s, u, inf)
            self.rollouts += g.size * (self.T - s) / self.T
            for j, col in enumerate(g):
                J[:, col] = (self._residual(q[j], parts[j][1], parts[j][2]) - ev["r"]) / hx[col]
        return J

    def _run_from(self, ev, s, u, inf):
        """q (B x T x 7) of excitations ``u`` (B x T x muscles) equal to the nominal's (``ev``)
        before frame s: the nominal's states up to its last checkpoint at or before s, then
        rolled out from its state and solver warm start there (``sim.resume``: the columns then
        differ from the nominal by the perturbation alone, not by a cold-started solver)."""
        if u.shape[1] - s < 2:  # keys past the simulated frames (a user's key beyond the scene's end): no effect
            return np.repeat(ev["q"][None], u.shape[0], axis=0)
        run = ev["run"]
        c = min(s // run.every, run.warm.shape[0] - 1)
        s = c * run.every
        u_tail = u[:, s:]
        B, Ts = u_tail.shape[:2]
        ctrl = np.zeros((B, Ts - 1, self.model.nu))
        ctrl[:, :, inf.muscles] = u_tail[:, :-1]
        ctrl = np.repeat(ctrl, self.n_sub, axis=1)
        if self.base is not None:
            ctrl[:, :, inf.base_act] = self.base.controls(self.n_sub, self.model.opt.timestep)[
                None, s * self.n_sub:(self.T - 1) * self.n_sub]
        nstep = (Ts - 1) * self.n_sub
        out = np.empty((B, nstep, inf.nstate))
        pool = rollout.rollout_pool(self.threads)
        state0 = np.repeat(ev["states"][s][None], B, axis=0)
        pool.rollout([self.model] * B, inf.data(self.threads), state0, ctrl, nstep=nstep, state=out,
                     skip_checks=True, initial_warmstart=np.repeat(run.warm[c][None], B, axis=0),
                     chunk_size=max(1, B // (2 * self.threads)))
        q = np.repeat(ev["q"][None], B, axis=0)
        q[:, s + 1:] = out[:, np.arange(1, Ts) * self.n_sub - 1][:, :, 1 + inf.qadr]
        return q


    def march(self, x, window=4, step=2, lookahead=10, max_iter=6, progress=None, screen=0, seed=0,
              refresh=3, method="trust-region"):
        """Time-marching start: optimise ``window`` consecutive keys of every curve at a time
        against the targets up to ``lookahead`` frames past them, each window rolled out only
        over its own span from the current state (so the long open-loop throw never has to
        be fitted at once), then move on by ``step`` keys. Returns the new x.

        ``screen`` > 0: before each window's local solve, ``screen`` candidate starts (every
        curve held at one level over the window, the levels a scrambled Halton set in
        [0, c_max]^N seeded with ``seed``, plus all curves at 0) are rolled out in one batch
        beside the current keys, and the solve starts from the best. A local solve alone
        stalls where a joint sits on its limit (a small change of the keys moves nothing, so
        the difference Jacobian is zero there) and the greedy march cannot recover later."""
        x = np.asarray(x, dtype=float).copy()
        levels = self._screen_levels(screen, seed)
        f = self.frames[0]
        if not np.all(self.frames == f):
            return x  # per-curve key frames: no common windows; the global solve does it all
        ev = self.evaluate(x)
        states = ev["states"].copy()
        inf = MS.info(self.model)
        n_win = max(1, int(np.ceil(max(self.K - window, 0) / step)) + 1)
        for w_i, j0 in enumerate(range(0, max(self.K - window, 0) + 1 if self.K > window else 1, step)):
            if self.cancel is not None and self.cancel():
                raise Cancelled()
            keys = np.arange(j0, min(j0 + window, self.K))
            sel = (np.arange(self.N)[:, None] * self.K + keys[None]).ravel()
            s0 = int(np.floor(f[max(j0 - 2, 0)])) if j0 >= 2 else 0
            end = int(min(self.T - 1, np.ceil(f[min(j0 + window, self.K - 1)]) + lookahead))
            tsel = (self.idx > s0) & (self.idx <= end)
            if not tsel.any() or end <= s0:
                continue
            t_idx, t_q = self.idx[tsel] - s0, self.tq[tsel]

            def sim(Xs):
                B = Xs.shape[1]
                X = np.repeat(x[:, None], B, axis=1)
                X[sel] = Xs
                parts = self._parts_many(X)
                u = np.stack([p[2][s0:end + 1] for p in parts])
                start = (MS.initial_state(self.model, self.q0, None, u[:, 0], self.base, B) if s0 == 0
                         else np.repeat(states[s0][None], B, axis=0))
                st = self._states_from(start, u, s0, inf)
                self.rollouts += B * (end - s0) / self.T
                return parts, st

            def residual(Xs):
                Xs = np.asarray(Xs, dtype=float).reshape(len(sel), -1)
                parts, st = sim(Xs)
                out = []
                for b, (v, C, a) in enumerate(parts):
                    q = st[b][:, 1 + inf.qadr]
                    r_q = ((q[t_idx] - t_q) * self.row).T.ravel()
                    out.append(np.concatenate([np.where(np.isfinite(r_q), r_q, 10.0),
                                               self.s_orig * (C[:, s0:end + 1] - self.C_orig[:, s0:end + 1]).ravel(),
                                               self.s_eff * a[s0:end + 1].ravel()]))
                return np.stack(out, axis=1)

            xs = x[sel]
            if levels is not None:
                cands = np.concatenate([xs[:, None], np.repeat(levels, keys.size, axis=1).T], axis=1)
                r = residual(cands)
                xs = cands[:, int(np.argmin(np.sum(r * r, axis=0)))]
            bounds = [self.lower[sel], self.upper[sel]]
            jac = None if method == "lm" else solver.Broyden(
                lambda x_, r_: mjmin.jacobian_fd(residual, x_[:, None], r_[:, None], FD_STEP, 0,
                                                 [b[:, None] for b in bounds])[0], refresh)
            xs = _solve(method, xs, residual, bounds, jac, max_iter)
            x[sel] = xs
            _, st = sim(xs[:, None])
            states[s0:end + 1] = st[0]
            if progress is not None:
                progress(w_i / n_win, f"marching window {w_i + 1}/{n_win}")
        return x

    def _screen_levels(self, n, seed):
        """(n + 1) x N levels in [0, c_max]: all zero, then a scrambled Halton set (None if n = 0)."""
        if not n:
            return None
        if not isinstance(n, int) or n < 0:
            raise SynergistError(f"myoarm optimise: screen = {n!r} must be an integer >= 0")
        from scipy.stats import qmc

        pts = qmc.Halton(d=self.N, scramble=True, seed=int(seed)).random(int(n))
        return np.vstack([np.zeros(self.N), pts * self.c_max[None]])

    def _states_from(self, state, u, s0, inf):
        """Full states (B x len(u) x nstate) rolled out from ``state`` (B x nstate) at frame s0."""
        B, Ts = u.shape[:2]
        ctrl = np.zeros((B, Ts - 1, self.model.nu))
        ctrl[:, :, inf.muscles] = u[:, :-1]
        ctrl = np.repeat(ctrl, self.n_sub, axis=1)
        if self.base is not None:
            ctrl[:, :, inf.base_act] = self.base.controls(self.n_sub, self.model.opt.timestep)[
                None, s0 * self.n_sub:(s0 + Ts - 1) * self.n_sub]
        nstep = (Ts - 1) * self.n_sub
        out = np.empty((B, nstep, inf.nstate))
        threads = self.threads if B > 1 else 0
        rollout.rollout_pool(threads).rollout(
            [self.model] * B, inf.data(max(threads, 1)), state, ctrl, nstep=nstep,
            state=out, skip_checks=True, chunk_size=max(1, B // (2 * max(threads, 1))) if B > 1 else None)
        return np.concatenate([state[:, None], out[:, np.arange(1, Ts) * self.n_sub - 1]], axis=1)


# A warm start's fresh difference Jacobian every WARM_REFRESH iterations (Broyden between). On
# bench/myoarm.py's real clip, re-optimising after one key moved by 0.05-0.1: every 3 (the cold
# solve's) 2.0-2.3 s, 112-122 throw-equivalents; every 5 1.3-1.9 s, 55-80, objective 11.44-11.53;
# every 8 0.8-1.2 s, 29-42, 11.53-11.54 (the cold solve from the same keys: 6.2-7.5 s, 11.49-11.67).
WARM_REFRESH = 5
# ... and the LM's regulariser steps x10^0.5 per rejected point: a warm start begins near the
# optimum, where the default 10^0.1 ladder spent 40-60 single throws climbing to mujoco.minimize's
# mu_max before it stopped (Blender's MyoArm Optimise test: 112 of the warm solve's 115).
WARM_MU_FACTOR = 10.0 ** 0.5


def _model_key(model):
    """A fingerprint (hex) of the arrays that set a MyoArm's muscle dynamics and its step."""
    import hashlib

    h = hashlib.sha1()
    for a in (model.actuator_gainprm, model.actuator_biasprm, model.actuator_dynprm, model.actuator_lengthrange,
              model.body_mass, model.dof_damping, model.jnt_range, np.array([model.opt.timestep])):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()


@dataclass(frozen=True)
class WarmStart:
    """What a later :func:`optimise_keys` of the same problem starts from (in memory only):
    the last Jacobian of the global solve (residuals x keys), its last nonzero regulariser, and what
    the Jacobian belongs to (the model, key frames, target frames, residual rows and scaling)."""
    jacobian: np.ndarray
    regulariser: float
    model_key: str
    frames: np.ndarray
    idx: np.ndarray
    row: np.ndarray
    n_residuals: int

    @classmethod
    def of(cls, prob, J, mu, m):
        return cls(np.array(J, dtype=float), float(mu), _model_key(prob.model), prob.frames.copy(), prob.idx.copy(),
                   prob.row.copy(), int(m))

    def unusable(self, prob, m):
        """Why this warm start does not fit ``prob`` (one line), or None."""
        if self.model_key != _model_key(prob.model):
            return "the model changed"
        if self.frames.shape != prob.frames.shape or not np.array_equal(self.frames, prob.frames):
            return "the key frames changed"
        if self.idx.shape != prob.idx.shape or not np.array_equal(self.idx, prob.idx) or self.n_residuals != m:
            return "the target frames changed"
        if not np.allclose(self.row, prob.row, rtol=0.2, atol=0.0):
            return "the DoF weights or the targets' spread changed"
        return None


def optimise_keys(model, mmap, W, key_frames, key_values, target_idx, target_q, rate_hz=100.0, n_frames=None,
                  weights=None, reg_orig=REG_ORIG, reg_effort=REG_EFFORT, C_orig=None, q0=None, base=None,
                  max_iter=15, ftol=1e-3, atol=1e-5, refresh=3, threads=2, groups=16, seed=0,
                  march=False, window=4, step=2, lookahead=10, progress=None, cancel=None, c_max=None,
                  march_iter=6, screen=0, march_passes=1, march_refresh=3,
                  method="lm", march_method="trust-region", warm=None, ahead=None):
    """Optimise the c_i key values so that MyoArm's seven DoF hit the targets.

    ``model`` a compiled MyoArm (``spec.build``, possibly adapted); ``mmap`` its
    :class:`muscle_map.MuscleMap`; ``W`` (channels x N); ``key_frames`` (K,) or (N x K) frames
    at ``rate_hz``; ``key_values`` (N x K) in [0, 1]; ``target_idx`` (M,) frames and
    ``target_q`` (M x 7) rad; ``weights`` {dof: w}; ``base`` the trunk trajectory;
    ``refresh``: a fresh difference Jacobian every ``refresh`` iterations, Broyden updates in
    between (1: always fresh). ``c_max`` (N,) >= 1: the keys' upper bounds (default 1 each;
    a = W c saturates at 1 anyway, so 1 / max_j W_ji lets synergy i drive its strongest
    muscle fully). ``march``: start from :meth:`KeyProblem.march` (``window``
    keys per curve at a time, moving by ``step`` keys, targets up to ``lookahead`` frames
    past the window, ``march_iter`` solver iterations per window) before the global solve: for long open-loop trials whose start is far
    from the targets; ``screen`` candidate starting levels per window (seeded with ``seed``, see
    :meth:`KeyProblem.march`); ``march_passes`` marches, each from the last one's keys, kept
    while the whole-trial objective falls; ``march_refresh``: a window's fresh difference Jacobian
    every ``march_refresh`` iterations, Broyden updates between ("trust-region" only); ``method``
    the solver (METHODS:
    "lm" or "trust-region") of the global solve, ``march_method`` of the march's windows ("lm" with
    no Broyden updates: the march before issue 20). ``warm``: a previous result's ``warm``
    (:class:`WarmStart`) of the same problem (an animator re-optimising after a small edit): the
    march is skipped and the global solve starts from its Jacobian and regulariser, a fresh
    Jacobian every ``max(refresh, WARM_REFRESH)`` iterations (where it does
    not fit this problem, the message says why and the solve starts cold). ``ahead``: the global LM's
    trial points per residual call, rolled out side by side (``sim.lm``: the same iterates; default
    ``threads``, 1 in a batch worker; 1: mujoco.minimize's one by one). ``progress(fraction, msg)``; ``cancel() -> bool`` (raises
    errors.Cancelled). Returns :class:`OptResult`.
    """
    t0 = time.perf_counter()
    prob = KeyProblem(model, mmap, W, key_frames, key_values, target_idx, target_q, rate_hz, n_frames, weights,
                      reg_orig, reg_effort, C_orig, q0, base, threads, groups, cancel, c_max)
    if not isinstance(max_iter, int) or max_iter < 0:
        raise SynergistError(f"myoarm optimise: max_iter = {max_iter!r} must be an integer >= 0")
    if not isinstance(refresh, int) or refresh < 1:
        raise SynergistError(f"myoarm optimise: refresh = {refresh!r} must be an integer >= 1")
    if not isinstance(march_refresh, int) or march_refresh < 1:
        raise SynergistError(f"myoarm optimise: march_refresh = {march_refresh!r} must be an integer >= 1")
    for name, m in (("method", method), ("march_method", march_method)):
        if m not in METHODS:
            raise SynergistError(f"myoarm optimise: {name} {m!r} is not one of {', '.join(METHODS)}")
    x0 = prob.x0()
    ev0 = prob.evaluate(x0)
    r0, q_before = ev0["r"].copy(), ev0["q"].copy()
    x_start, marched = x0, []
    why_cold = None if warm is None else warm.unusable(prob, r0.size)
    use_warm = warm is not None and why_cold is None
    if march and not use_warm:
        best = float(r0 @ r0)
        for p in range(int(march_passes)):
            xm = prob.march(x_start, window, step, lookahead, max_iter=march_iter, screen=screen, seed=seed + p,
                            refresh=march_refresh, method=march_method,
                            progress=None if progress is None else
                            (lambda f, m, p=p: progress(f, f"pass {p + 1}/{march_passes}: {m}")))
            obj = prob.objective(xm)
            marched.append(obj)
            if obj >= best:
                break
            x_start, best = xm, obj
    iters, mu_last = [0], [0.0]
    jacobian = solver.Broyden(lambda x, r: prob.fd_jacobian(x), refresh)
    mu_min, mu_factor = None, LM_MU_FACTOR
    if use_warm:  # the last solve's Jacobian (one iteration old) and, as the floor, a tenth of its regulariser
        jacobian.refresh = max(refresh, WARM_REFRESH)
        jacobian.prime(warm.jacobian, age=1)
        mu_min, mu_factor = max(1e-6, 0.1 * warm.regulariser), WARM_MU_FACTOR

    def on_iter(trace):
        iters[0] = len(trace) - 1
        mu = float(getattr(trace[-1], "regularizer", 0.0))
        mu_last[0] = mu if mu > 0 else mu_last[0]  # the last nonzero one (the LM drops it to 0 after good steps)
        if progress is not None:
            progress(min(1.0, iters[0] / max(max_iter, 1)), f"iteration {iters[0]}: objective {float(trace[-1].objective):.4g}")
        if cancel is not None and cancel():
            raise Cancelled()
        if solver.stalled(trace, ftol, 0.5 * atol):
            solver.stop(trace)

    try:
        x = _solve(method, x_start, prob.residual, [prob.lower, prob.upper], jacobian, max_iter, on_iter, mu_min,
                   mu_factor, ahead=rollout.threads_allowed(prob.threads) if ahead is None else int(ahead))
        message = f"{iters[0]} iterations (max_iter {max_iter})"
    except solver.Converged as done:
        x, message = done.x, f"converged after {iters[0]} iterations"
    if prob.objective(x) > prob.objective(x_start):
        x = x_start
    if use_warm:
        message += "; warm start: the last solve's Jacobian and regulariser, no march"
    elif warm is not None:
        message += f"; no warm start ({why_cold})"
    if marched:
        message += (f"; marching start ({len(marched)} pass(es), {screen} screened levels per window): objective "
                    + " -> ".join(f"{v:.4g}" for v in [float(r0 @ r0)] + marched))
    ev = prob.evaluate(x)
    if progress is not None:
        progress(1.0, "done")
    return OptResult(key_frames=prob.frames.copy(), key_values=ev["v"].copy(), C=ev["C"].copy(),
                     q=ev["q"].copy(), q_before=q_before, r2_before=r2_at(q_before, prob.idx, prob.tq),
                     r2_after=r2_at(ev["q"], prob.idx, prob.tq), objective_before=float(r0 @ r0),
                     objective_after=float(ev["r"] @ ev["r"]), seconds=time.perf_counter() - t0,
                     iterations=iters[0], rollouts=prob.rollouts, seed=int(seed), message=message,
                     weights=prob.weights,
                     warm=None if jacobian.J is None else WarmStart.of(prob, jacobian.J, mu_last[0], r0.size),
                     started_warm=use_warm)
