"""Keyframe re-optimisation of synergy coefficients (bpy-free): the thesis's suggested fix.

The thesis (4.4, Eq 4.9) re-optimised c_i(t) one 10 ms step at a time (8-12 h per throw);
its perspective (4.6) was to optimise a few control points per curve in one dynamic
optimisation. Here the control points are the F-curve keys of the c_i: the decision
variables are the key values (optionally also the interior key frames), bounded to
[0, c_max_i] (c_max_i: where synergy i alone saturates its strongest muscle, 1 / max_j W_ji,
at least 1, and never below the given keys: the given C is never clipped);
between keys each curve is the PCHIP interpolant of ``sim/keys.py`` (reproducible in Blender
with the handles of ``keys.bezier_handles``). W is fixed. The objective (least squares):

    sum_b w_b / (M s_b^2) sum_{k in targets} (q_b(t_k) - q*_b(t_k))^2      joint error
  + reg_orig / (N T) sum_{i,t} (c_i(t) - c_i,orig(t))^2                     keep the human c_i
  + reg_effort / (6 T) sum_{m,t} a_m(t)^2                                    effort

with M target samples, s_b the spread (standard deviation) of the targets of DoF b, so the
first term is sum_b w_b (1 - r^2_b) over the targets. Only the keyed frames count: sparse
targets are the normal case, dense mocap works too.

Solver: ``mujoco.minimize.least_squares`` (bounded Gauss-Newton / Levenberg-Marquardt) with
an exact-to-first-order Jacobian from ``sim/thesis/sensitivity.py`` (tangent-linear propagation
through the linearised 100 Hz sample map, one batched multithreaded rollout per iteration)
instead of finite differences over whole rollouts. Deterministic: no random numbers; the
seed is only recorded. ``progress(fraction, msg)`` is called and ``cancel() -> bool`` checked
every iteration and every evaluation; on cancel :func:`optimise_keys` raises
``errors.Cancelled`` (the one cancellation signal; nothing the caller passed in is modified,
ever). The tunables are one :class:`OptimiseSettings` (shared by the CLI and Blender).
"""

import io
import re
import time
from dataclasses import dataclass

import mujoco.minimize as mjmin
import numpy as np

from ...analysis import metrics
from ... import defaults
from ...errors import Cancelled, SynergistError
from .. import keys as K
from .. import solver
from ..results import OptResult  # noqa: F401  (the one result of both arms)
from . import sensitivity
from . import simulate as S
from .description import DOFS, MUSCLE_DOF, MUSCLES

REG_ORIG = defaults.OPTIMISE["reg_orig"]      # keep-close-to-the-original-c_i weight (defaults.py)
REG_EFFORT = defaults.OPTIMISE["reg_effort"]  # effort weight (defaults.py)
MIN_SPREAD_RAD = 1e-3  # floor of the per-DoF target spread s_b (rad)


@dataclass(frozen=True)
class OptimiseSettings:
    """The tunables of :func:`optimise_keys` (one set of defaults for the CLI and Blender).

    ``weights`` per DoF (dict name -> w, or 3 numbers; None: 1 each); ``dofs`` the DoFs that
    count; ``reg_orig``, ``reg_effort`` the weights of the keep-close and effort terms (module
    doc); ``optimise_frames`` also moves the interior key frames; ``max_iter`` solver
    iterations; ``ftol``, ``atol``: stop when two successive iterations each lower the
    objective by less than ``max(ftol * objective, atol)`` (atol 1e-5: about 1e-5 of r^2);
    ``threads`` rollout threads; ``seed`` recorded only (the method is deterministic);
    ``jacobian`` "tangent" (``sim/thesis/sensitivity.py``) or "fd" (mujoco.minimize's finite
    differences over one batched rollout, the peer of bench/optimise.py). Copy with changes:
    ``dataclasses.replace(settings, max_iter=5)``.
    """

    weights: object = None
    dofs: tuple = DOFS
    reg_orig: float = REG_ORIG
    reg_effort: float = REG_EFFORT
    optimise_frames: bool = False
    max_iter: int = defaults.OPTIMISE["max_iter"]
    ftol: float = defaults.OPTIMISE["ftol"]
    atol: float = 1e-5
    threads: int = 2
    seed: int = 0
    jacobian: str = "tangent"

    def __post_init__(self):
        object.__setattr__(self, "dofs", tuple(self.dofs))
        if isinstance(self.weights, (list, np.ndarray)):
            object.__setattr__(self, "weights", tuple(float(w) for w in self.weights))
        if not isinstance(self.max_iter, (int, np.integer)) or isinstance(self.max_iter, bool) or self.max_iter < 0:
            raise SynergistError(f"optimise: max_iter = {self.max_iter!r} must be an integer >= 0")
        if self.jacobian not in ("tangent", "fd"):
            raise SynergistError(f"optimise: jacobian = {self.jacobian!r} must be 'tangent' or 'fd'")
        for name in ("reg_orig", "reg_effort", "ftol", "atol"):
            val = getattr(self, name)
            if not isinstance(val, (int, float)) or not np.isfinite(val) or val < 0:
                raise SynergistError(f"optimise: {name} = {val!r} must be a finite number >= 0")
        if not isinstance(self.threads, (int, np.integer)) or self.threads < 1:
            raise SynergistError(f"optimise: threads = {self.threads!r} must be a positive integer")


def frames_from_times(times_s, rate_hz=100.0):
    """Nearest sample indices (int array) of target times ``times_s`` (s) at ``rate_hz`` (Hz)."""
    t = np.asarray(times_s, dtype=float)
    if not np.all(np.isfinite(t)) or np.any(t < 0):
        raise SynergistError("targets: target times must be finite and >= 0 s")
    return np.rint(t * float(rate_hz)).astype(int)


def r2_at(q, target_idx, target_q, dofs=DOFS):
    """r^2 per DoF (``analysis.metrics.r2``: SS_tot about the target mean, Eq 2.12) of q
    (T x 3) at the target frames, for the DoFs named in ``dofs``."""
    all_dofs = metrics.r2_columns(np.asarray(q, dtype=float)[np.asarray(target_idx)], target_q, DOFS)
    return {name: v for name, v in all_dofs.items() if name in dofs}


def c_max(W, key_values=None):
    """(N,) the keys' upper bounds c_max_i of :class:`KeyProblem`: where synergy i alone saturates
    its strongest muscle, 1 / max_j W_ji (W: 6 x N or T x 6 x N, the largest over time; 1 for an
    all-zero column), at least 1, and never below the given keys ``key_values`` (N x K) when given."""
    W = np.asarray(W, dtype=float)
    w_top = np.max(W.reshape(-1, W.shape[-1]), axis=0)
    out = np.maximum(1.0, np.where(w_top > 0, 1.0 / np.maximum(w_top, 1e-12), 1.0))
    if key_values is not None:
        out = np.maximum(out, np.asarray(key_values, dtype=float).reshape(out.size, -1).max(axis=1))
    return out


class KeyProblem:
    """The least-squares problem of :func:`optimise_keys` (exposed for tests and benches)."""

    def __init__(self, model, W, key_frames, key_values, target_idx, target_q, settings=None, *,
                 rate_hz=100.0, n_frames=None, C_orig=None, q0=None, qd0=None, cancel=None, base=None):
        settings = OptimiseSettings() if settings is None else settings
        weights, dofs, threads = settings.weights, settings.dofs, settings.threads
        reg_orig, reg_effort, optimise_frames = settings.reg_orig, settings.reg_effort, settings.optimise_frames
        v = np.asarray(key_values, dtype=float)
        if v.ndim == 1:
            v = v[None]
        if v.ndim != 2 or v.shape[1] < 1:
            raise SynergistError(f"optimise: key_values shape {np.shape(key_values)} is not N x K")
        if not np.all(np.isfinite(v)):
            raise SynergistError("optimise: key values contain NaN or inf")
        N, nk = v.shape
        f = np.asarray(key_frames, dtype=float)
        if f.shape in ((nk,), (N, nk)):
            f = np.broadcast_to(f, (N, nk)).copy()
        else:
            raise SynergistError(f"optimise: key_frames shape {np.shape(key_frames)} does not "
                                 f"match key_values {v.shape}")
        for i in range(N):
            K._check_keys(f[i], v[i])
        idx = np.asarray(target_idx)
        if idx.ndim != 1 or idx.size < 2 or not np.issubdtype(idx.dtype, np.integer):
            raise SynergistError("optimise: target_idx must be a 1-D array of at least 2 integer "
                                 "frames (use frames_from_times for times in s)")
        tq = np.asarray(target_q, dtype=float)
        if tq.shape != (idx.size, len(DOFS)) or not np.all(np.isfinite(tq)):
            raise SynergistError(f"optimise: target_q shape {tq.shape} must be "
                                 f"{idx.size} x {len(DOFS)} finite angles (rad)")
        T = int(n_frames) if n_frames is not None else int(max(idx.max(), f.max()) + 1)
        if idx.min() < 0 or idx.max() >= T or T < 2:
            raise SynergistError(f"optimise: target frames span [{idx.min()}, {idx.max()}], "
                                 f"outside the {T} simulated frames")
        bad = [d for d in dofs if d not in DOFS]
        if bad or not dofs:
            raise SynergistError(f"optimise: unknown DoF(s) {bad} (choose from {', '.join(DOFS)})")
        w = np.ones(len(DOFS)) if weights is None else np.asarray(
            [weights.get(d, 1.0) for d in DOFS] if isinstance(weights, dict) else weights, dtype=float)
        if w.shape != (len(DOFS),) or np.any(w < 0) or not np.all(np.isfinite(w)):
            raise SynergistError(f"optimise: weights {weights!r} must be 3 non-negative numbers")
        # private copies: nothing the caller changes later (in place) can reach cached evaluations
        self.W = np.array(W, dtype=float)
        S.activations_from_synergies(self.W, np.zeros((N, T)))  # W's shape against the N curves, T frames
        # A DoF none of whose muscles the synergies drive (their W rows 0: e.g. mapped to none: the shared
        # upper-limb trial has no forearm EMG) is not matched: the c_i move it only through the other
        # joints' swing, so matching it trades their fit for it (that trial's second window: elbow
        # r^2 0.918 matching the passive wrist, 1.000 without)
        driven = dict(zip(MUSCLES, np.any(self.W.reshape(-1, *self.W.shape[-2:]) != 0, axis=(0, 2))))
        self.undriven = tuple(d for d in DOFS if d in dofs and not any(driven[m] for m in MUSCLES if MUSCLE_DOF[m] == d))
        if all(d in self.undriven for d in dofs):
            raise SynergistError(f"optimise: no synergy drives a muscle of {', '.join(self.undriven)} "
                                 "(their weights W are 0: mapped to none?): nothing to match")
        w = w * np.array([d in dofs and d not in self.undriven for d in DOFS])
        self.weights = dict(zip(DOFS, (float(x) for x in w)))
        self.model, self.rate_hz, self.T, self.N, self.K = model, float(rate_hz), T, N, nk
        self.c_max = c_max(self.W, v)
        self.frames0, self.values0 = f, np.clip(v, 0.0, self.c_max[:, None])
        self.idx, self.tq, self.dofs = idx.astype(int), tq.copy(), tuple(d for d in DOFS if d in dofs)
        self.t_frames = np.arange(T, dtype=float)
        self.C_orig = (self.curves(self.frames0, self.values0) if C_orig is None
                       else np.array(C_orig, dtype=float))
        if self.C_orig.shape != (N, T):
            raise SynergistError(f"optimise: C_orig shape {self.C_orig.shape} is not {N} x {T}")
        spread = np.maximum(tq.std(axis=0), MIN_SPREAD_RAD)
        self.row_scale = np.sqrt(w / idx.size) / spread           # per DoF
        self.s_orig = np.sqrt(reg_orig / (N * T))
        self.s_eff = np.sqrt(reg_effort / (len(MUSCLES) * T))
        self.optimise_frames = bool(optimise_frames) and nk > 2
        if q0 is None and 0 in self.idx:
            q0 = self.tq[int(np.flatnonzero(self.idx == 0)[0])]  # start at rest in the keyed first pose
        if base is not None and base.n_frames != T:
            raise SynergistError(f"optimise: the trunk trajectory has {base.n_frames} frames, the throw {T}")
        self.sim = sensitivity.ArmRollout(model, rate_hz, q0, qd0, threads, base=base)
        self.q0, self.qd0 = self.sim.start_pose()
        self.cancel = cancel
        self._cache = {}
        lo_v, hi_v = np.zeros(N * nk), np.repeat(self.c_max, nk)
        if self.optimise_frames:
            inner = f[:, 1:-1]
            mid_lo = 0.5 * (f[:, :-2] + inner) + 0.25
            mid_hi = 0.5 * (inner + f[:, 2:]) - 0.25
            self.lower = np.concatenate([lo_v, mid_lo.ravel()])
            self.upper = np.concatenate([hi_v, mid_hi.ravel()])
        else:
            self.lower, self.upper = lo_v, hi_v

    # --- decision vector <-> keys ---------------------------------------------------------
    def x0(self):
        x = [self.values0.ravel()]
        if self.optimise_frames:
            x.append(self.frames0[:, 1:-1].ravel())
        return np.concatenate(x)

    def unpack(self, x):
        x = np.array(x, dtype=float).ravel()  # a copy: the keys never alias the solver's x
        v = x[:self.N * self.K].reshape(self.N, self.K)
        f = self.frames0.copy()
        if self.optimise_frames:
            f[:, 1:-1] = x[self.N * self.K:].reshape(self.N, self.K - 2)
        return f, v

    def curves(self, frames, values):
        """Dense C (N x T) from keys (PCHIP, constant outside the keys), clipped to [0, c_max_i]."""
        C = np.vstack([K.curve_from_keys(frames[i], values[i], self.t_frames) for i in range(len(values))])
        return np.clip(C, 0.0, self.c_max[:len(values), None])

    # --- evaluation -----------------------------------------------------------------------
    def evaluate(self, x):
        """Dict with C, a (T x 6), states, q (T x 3) and the residual r for one x."""
        x = np.array(x, dtype=float).ravel()
        key = x.tobytes()
        if key not in self._cache:
            ev = self._evaluate_batch(x.reshape(-1, 1))[0]
            for v in ev.values():  # read-only: a cached evaluation cannot be changed by its users
                v.flags.writeable = False
            self._cache = {key: ev}
        return self._cache[key]

    def _evaluate_batch(self, X):
        """Evaluate the columns of X (n x B) with one batched rollout; list of dicts."""
        if self.cancel is not None and self.cancel():
            raise Cancelled()
        outs = []
        for b in range(X.shape[1]):
            f, v = self.unpack(X[:, b])
            C = self.curves(f, v)
            outs.append({"C": C, "a": S.activations_from_synergies(self.W, C), "frames": f, "values": v})
        states = self.sim.run(np.stack([o["a"] for o in outs]))
        for o, st in zip(outs, states):
            q = self.sim.angles(st)
            r_q = ((q[self.idx] - self.tq) * self.row_scale).T.ravel()
            o.update(states=st, q=q, r=np.concatenate(
                [r_q, self.s_orig * (o["C"] - self.C_orig).ravel(), self.s_eff * o["a"].ravel()]))
        return outs

    def residual(self, X):
        """Vectorised residual for mujoco.minimize: X (n x B) -> (m x B), one rollout batch."""
        X = np.asarray(X, dtype=float).reshape(len(self.lower), -1)
        if X.shape[1] == 1:
            return self.evaluate(X[:, 0])["r"][:, None]  # cached for the Jacobian that follows
        return np.stack([o["r"] for o in self._evaluate_batch(X)], axis=1)

    def objective(self, x):
        r = self.evaluate(x)["r"]
        return float(r @ r)

    def curve_jacobian(self, ev, h=1e-7):
        """dC/dx (N x T x n) by differences of the (cheap) interpolation."""
        f, v = ev["frames"], ev["values"]
        n = len(self.lower)
        dC = np.zeros((self.N, self.T, n))
        for i in range(self.N):
            # all K value perturbations of curve i in one vectorised PCHIP evaluation
            hv = np.where(v[i] > 0.5 * self.c_max[i], -h, h)
            vp = v[i][None, :] + np.diag(hv)
            Cp = np.clip(K.curve_from_keys(f[i], vp, self.t_frames), 0.0, self.c_max[i])
            dC[i, :, i * self.K:(i + 1) * self.K] = ((Cp - ev["C"][i]) / hv[:, None]).T
            if self.optimise_frames:
                base = self.N * self.K + i * (self.K - 2)
                for k in range(1, self.K - 1):
                    fp = f[i].copy()
                    fp[k] += 1e-5
                    Cp = np.clip(K.curve_from_keys(fp, v[i], self.t_frames), 0.0, self.c_max[i])
                    dC[i, :, base + k - 1] = (Cp - ev["C"][i]) / 1e-5
        return dC

    def jacobian(self, x, r=None):
        """Jacobian (m x n) of the residual at x: tangent-linear through the simulation."""
        ev = self.evaluate(x)
        if self.cancel is not None and self.cancel():
            raise Cancelled()
        dC = self.curve_jacobian(ev)
        Wt = self.W if self.W.ndim == 3 else np.broadcast_to(self.W, (self.T,) + self.W.shape)
        raw = np.einsum("tmn,ntj->tmj", Wt, dC)
        G = self.sim.clipped_derivative(np.einsum("tmn,nt->tm", Wt, ev["C"]), raw)  # T x 6 x n
        A, B, switch = self.sim.linearise(ev["states"], ev["a"], branches=True)
        dq = self.sim.angle_sensitivities(A, B, G, branches=switch)   # T x 3 x n
        J_q = (dq[self.idx] * self.row_scale[None, :, None]).transpose(1, 0, 2).reshape(-1, dq.shape[2])
        return np.concatenate([J_q, self.s_orig * dC.reshape(-1, dC.shape[2]),
                               self.s_eff * G.reshape(-1, G.shape[2])])


def optimise_keys(model, W, key_frames, key_values, target_idx, target_q, settings=None, *,
                  rate_hz=100.0, n_frames=None, C_orig=None, q0=None, qd0=None, q_reference=None,
                  progress=None, cancel=None, base=None):
    """Optimise the values (and optionally frames) of the c_i keys so that the muscle-driven
    motion hits the target angles.

    ``model`` the arm (``sim.thesis.model.build_model``); ``W`` (6 x N, or T x 6 x N) fixed weights;
    ``key_frames`` (K,) shared or (N x K) per curve, frames at ``rate_hz`` (Hz);
    ``key_values`` (N x K) in [0, 1]; ``target_idx`` (M,) int frames and ``target_q`` (M x 3)
    rad the keyed joint angles (shoulder, elbow, wrist); ``settings`` an
    :class:`OptimiseSettings` (default: its defaults); ``n_frames`` T simulated frames
    (default: last target or key + 1); ``C_orig`` (N x T) the curves to stay close to
    (default: the initial keys' curves); ``q0``/``qd0`` initial pose (rad) / rates (rad/s) as
    in ``sim.thesis.simulate.simulate`` (default q0: the target at frame 0 when frame 0 is keyed, else
    the model's keyframe pose); ``q_reference`` (T x 3) rad optional dense reference for the
    ``r2_dense_*`` figures; ``progress(fraction, msg)``; ``cancel() -> bool``: when it returns
    True, ``errors.Cancelled`` is raised (as is any Cancelled raised by ``progress``);
    ``base`` the trunk's ``sim.base.BaseTrajectory`` (T frames) for a model on a moving trunk
    (``settings.base``), or None. Returns an :class:`OptResult` (its ``settings`` the ones
    used); its q is ``simulate.simulate(model, activations_from_synergies(W, C), rate_hz,
    q0=res.q0, qd0=res.qd0, base=base).q`` exactly.
    """
    t0 = time.perf_counter()
    settings = OptimiseSettings() if settings is None else settings
    if not isinstance(settings, OptimiseSettings):
        raise SynergistError(f"optimise: settings {settings!r} is not an OptimiseSettings")
    max_iter, ftol, atol, seed, jacobian = (settings.max_iter, settings.ftol, settings.atol, settings.seed,
                                            settings.jacobian)
    prob = KeyProblem(model, W, key_frames, key_values, target_idx, target_q, settings, rate_hz=rate_hz,
                      n_frames=n_frames, C_orig=C_orig, q0=q0, qd0=qd0, cancel=cancel, base=base)
    x0 = prob.x0()
    iters = [0]

    def on_iter(trace):
        iters[0] = len(trace) - 1
        if progress is not None:
            progress(min(1.0, iters[0] / max(max_iter, 1)),
                     f"iteration {iters[0]}: objective {float(trace[-1].objective):.4g}")
        if cancel is not None and cancel():
            raise Cancelled()
        if solver.stalled(trace, ftol, 0.5 * atol):
            solver.stop(trace)

    def finish(x, cancelled, message):
        ev = prob.evaluate(x)
        ev0 = prob.evaluate(x0)
        res = OptResult(
            key_frames=ev["frames"].copy(), key_values=ev["values"].copy(), C=ev["C"].copy(),
            q=ev["q"].copy(), r2_before=r2_at(ev0["q"], prob.idx, prob.tq, prob.dofs),
            r2_after=r2_at(ev["q"], prob.idx, prob.tq, prob.dofs),
            objective_before=float(ev0["r"] @ ev0["r"]), objective_after=float(ev["r"] @ ev["r"]),
            seconds=time.perf_counter() - t0, iterations=iters[0], rollouts=prob.sim.rollouts,
            seed=int(seed), cancelled=cancelled, message=message, q0=prob.q0.copy(), qd0=prob.qd0.copy(),
            c_max=prob.c_max.copy(), weights=dict(prob.weights),
            notes=[f"{d}: not matched (weight 0): no synergy drives its muscles "
                   f"{', '.join(m for m in MUSCLES if MUSCLE_DOF[m] == d)} (W rows 0)" for d in prob.undriven])
        if q_reference is not None:
            ref = np.asarray(q_reference, dtype=float)
            if ref.shape != (prob.T, len(DOFS)):
                raise SynergistError(f"optimise: q_reference shape {ref.shape} is not {prob.T} x 3")
            res.r2_dense_before = S.r2(ev0["q"], ref)
            res.r2_dense_after = S.r2(ev["q"], ref)
        res.settings = settings
        return res

    log = io.StringIO()  # mujoco.minimize's final line says why it stopped
    try:
        if cancel is not None and cancel():
            raise Cancelled()
        x, trace = mjmin.least_squares(x0, prob.residual, bounds=[prob.lower, prob.upper],
                                       jacobian=prob.jacobian if jacobian == "tangent" else None,
                                       eps=1e-6, max_iter=int(max_iter),
                                       verbose=mjmin.Verbosity.FINAL, output=log, iter_callback=on_iter,
                                       xtol=1e-6, gtol=1e-10)
    except solver.Converged as done:
        x, message = done.x, f"converged after {iters[0]} iterations"
    else:
        why = re.search(r"Terminated after \d+ iterations: ([^.]*)", log.getvalue())
        message = f"{iters[0]} iterations (max_iter {max_iter})" if iters[0] >= max_iter \
            else f"stopped after {iters[0]} iterations: " + (why.group(1).strip() if why else "unknown reason")
    prob.cancel = None
    # least_squares returns its best point; keep the start if it did not improve
    if prob.objective(x) > prob.objective(x0):
        x = x0
    if progress is not None:
        progress(1.0, "done")
    return finish(x, False, message)
