"""Offline muscle-parameter adaptation (thesis 4.3, Eq 4.8), bpy-free.

For each muscle-driven DoF b, with the other two DoFs following the target kinematically
(stiff position servos, their muscles off), simulate the whole throw driven by the initial
synergies and minimise sum_n (q_b(t_n) - q_b^d(t_n))^2 over P_b = [F0, l_mr, r] of b's two
muscles and b's rest angle q_r. The thesis's bounds (F0 > 0, sign(r) fixed by the muscle's
action, 0.8 <= l_mr / l_o <= 1.2, -180 deg <= q_r <= 180 deg) let a fit on real targets drift to
muscles no arm has; here every parameter stays in a stated physiological range
(:data:`PHYSIOLOGICAL_RANGES`, :func:`bounds_for`):

- F0 within 0.5-2 x its published value (Holzbaur et al. 2005, ``description.HOLZBAUR_2005``);
- l_mr / l_o within 0.8-1.2 (Eq 4.8, the thesis's bound; l_o as published);
- |r| within 0.5-2 x the model's starting moment arm (``description.MOMENT_ARMS_M``, of the
  size of Holzbaur's moment arms), sign fixed by the muscle's action: a stated range, not one
  read from a publication;
- q_r within the joint's range of motion (the DoF's ``range_rad``; a rest length reached
  only outside the joint's range has no anatomical meaning; tighter than the thesis's +-180 deg).

A start outside its range is moved onto the range (said in the report). :func:`parameter_table`
reports each fitted value beside its start and published value, with its range and whether it
sits on a bound.

Solver: ``mujoco.minimize.least_squares`` (box-bounded Levenberg-Marquardt) whose
finite-difference Jacobian evaluates all perturbed parameter vectors in one batch; every
batch is one ``mujoco.rollout`` call over per-candidate model copies on ``threads`` threads.
The thesis found its local solver (fmincon) sensitive to the start and suggested a global
method such as scatter search: here a seeded batch of candidates around the given
parameters is simulated at once, and the ``starts`` best seed the local solver; the best
result is kept.

Parameter vector per DoF (7 values, scaled to be of order 1):
[F0_a / F0_a^pub, F0_b / F0_b^pub, l_mr_a / l_o_a, l_mr_b / l_o_b, |r_a| / 1 cm, |r_b| / 1 cm, q_r (rad)]
with ^pub the published values.
"""

import copy
import io
import re
import time
from collections import namedtuple

import mujoco
import mujoco.minimize
import numpy as np

from ...analysis import metrics
from ...errors import SynergistError
from . import description as D
from . import model as Mo
from . import simulate as S

AdaptResult = namedtuple("AdaptResult", "desc r2_before r2_after seconds seed per_dof parameters",
                         defaults=(None,))
AdaptResult.__doc__ = ("desc: the adapted description; r2_before / r2_after: r^2 per DoF of the full "
                       "muscle-driven arm vs the target before / after; seconds: wall time (s); seed; "
                       "per_dof: {dof: {r2_isolated_before, r2_isolated_after, cost, starts, solver, params}}; "
                       "parameters: :func:`parameter_table` rows (fitted beside start and published).")

F0_BOUNDS = (0.5, 2.0)  # x the published F0 (Holzbaur et al. 2005)
LMR_BOUNDS = (0.8, 1.2)  # x l_o (Eq 4.8)
R_FACTOR_BOUNDS = (0.5, 2.0)  # x the model's starting |r| (description.MOMENT_ARMS_M)
FAIL_RESIDUAL_RAD = 10.0  # residual of a diverged simulation
AT_BOUND_FRACTION = 1e-3  # a value within this fraction of its range from a bound sits on it
PHYSIOLOGICAL_RANGES = {
    "F0_N": f"{F0_BOUNDS[0]:g}-{F0_BOUNDS[1]:g} x the published F0 (Holzbaur et al. 2005, Table 2)",
    "l_mr_m": f"{LMR_BOUNDS[0]:g}-{LMR_BOUNDS[1]:g} x the published l_o (thesis Eq 4.8)",
    "r_m": (f"{R_FACTOR_BOUNDS[0]:g}-{R_FACTOR_BOUNDS[1]:g} x the model's starting moment arm "
            "(description.MOMENT_ARMS_M), sign fixed by the muscle's action (a stated range)"),
    "rest_angle_rad": "the joint's range of motion (the DoF's range_rad)",
}


def bounds_for(desc, name):
    """Physiological bounds of the muscle ``name`` (m1..m6) of ``desc``:
    {"F0_N": (lo, hi) N, "l_mr_m": (lo, hi) m, "r_m": (lo, hi) m (signed)} and the published
    (or model-start) reference of each: {"F0_N": N, "l_mr_m": l_o m, "r_m": m}."""
    m = D.muscle(desc, name)
    f0_pub = D.HOLZBAUR_2005[name][1]
    r_ref = D.MOMENT_ARMS_M[name]
    r_lo, r_hi = sorted((r_ref * R_FACTOR_BOUNDS[0], r_ref * R_FACTOR_BOUNDS[1]))
    bounds = {"F0_N": (F0_BOUNDS[0] * f0_pub, F0_BOUNDS[1] * f0_pub),
              "l_mr_m": (LMR_BOUNDS[0] * m["l_o_m"], LMR_BOUNDS[1] * m["l_o_m"]),
              "r_m": (r_lo, r_hi)}
    return bounds, {"F0_N": f0_pub, "l_mr_m": m["l_o_m"], "r_m": r_ref}


def rest_angle_bounds(desc, dof_name):
    """(lo, hi) rad: the rest angle q_r of ``dof_name`` stays in the joint's range of motion."""
    lo, hi = D.dof(desc, dof_name)["range_rad"]
    return float(lo), float(hi)


def _at_bound(value, lo, hi):
    tol = AT_BOUND_FRACTION * (hi - lo)
    return "lower" if value <= lo + tol else "upper" if value >= hi - tol else None


def parameter_table(start, fitted, dofs=D.DOFS):
    """Rows {dof, muscle, parameter, unit, published, start, fitted, lower, upper, range,
    at_bound ("lower", "upper" or None), start_moved (the start lay outside its range)} for
    every adapted parameter of ``dofs``: ``start`` and ``fitted`` descriptions."""
    rows = []
    for d in dofs:
        for n in D.muscles_on(fitted, d):
            bounds, ref = bounds_for(fitted, n)
            for key, unit in (("F0_N", "N"), ("l_mr_m", "m"), ("r_m", "m")):
                lo, hi = bounds[key]
                v0, v = D.muscle(start, n)[key], D.muscle(fitted, n)[key]
                rows.append({"dof": d, "muscle": n, "parameter": key, "unit": unit,
                             "published": ref[key] if key != "r_m" else None,
                             "model_start": ref[key] if key == "r_m" else None,
                             "start": v0, "fitted": v, "lower": lo, "upper": hi,
                             "range": PHYSIOLOGICAL_RANGES[key], "at_bound": _at_bound(v, lo, hi),
                             "start_moved": not lo - 1e-12 <= v0 <= hi + 1e-12})
        lo, hi = rest_angle_bounds(fitted, d)
        v0, v = D.dof(start, d)["rest_angle_rad"], D.dof(fitted, d)["rest_angle_rad"]
        rows.append({"dof": d, "muscle": None, "parameter": "rest_angle_rad", "unit": "rad",
                     "published": None, "model_start": D.REST_ANGLES_RAD[d], "start": v0, "fitted": v,
                     "lower": lo, "upper": hi, "range": PHYSIOLOGICAL_RANGES["rest_angle_rad"],
                     "at_bound": _at_bound(v, lo, hi), "start_moved": not lo - 1e-12 <= v0 <= hi + 1e-12})
    return rows


def on_bounds(rows):
    """Human-readable notes for the rows of :func:`parameter_table` that sit on a bound."""
    return [f"{r['muscle'] or r['dof']} {r['parameter']} = {r['fitted']:.4g} {r['unit']} sits on its "
            f"{r['at_bound']} bound ({r['range']})" for r in rows if r["at_bound"]]


def perturb(desc, fraction=0.3, seed=0):
    """A copy of ``desc`` with every F0, l_mr, r and q_r multiplied by 1 + fraction or
    1 - fraction (signs drawn from ``seed``); l_mr stays within [0.8, 1.2] l_o."""
    rng = np.random.default_rng(seed)
    out = copy.deepcopy(desc)
    for m in out["muscles"]:
        s = rng.choice([-1.0, 1.0], size=3)
        m["F0_N"] *= 1 + s[0] * fraction
        m["l_mr_m"] = float(np.clip(m["l_mr_m"] * (1 + s[1] * fraction), LMR_BOUNDS[0] * m["l_o_m"],
                                    LMR_BOUNDS[1] * m["l_o_m"]))
        m["r_m"] *= 1 + s[2] * fraction
    for d in out["dofs"]:
        d["rest_angle_rad"] *= 1 + rng.choice([-1.0, 1.0]) * fraction
    return out


class _DofProblem:
    """The Eq 4.8 least-squares problem of one DoF: residuals for a batch of parameters."""

    def __init__(self, desc, dof, a, q_target, rate_hz, threads):
        self.desc, self.dof, self.threads = desc, dof, threads
        self.b = D.DOFS.index(dof)
        self.names = D.muscles_on(desc, dof)
        iso = copy.deepcopy(desc)
        iso["settings"]["servo_dofs"] = [d for d in D.DOFS if d != dof]
        self.model = Mo.build_model(iso)
        self.pool = []
        self.a, self.q_target, self.rate_hz = a, q_target, rate_hz
        self.kin = {d: q_target[:, i] for i, d in enumerate(D.DOFS) if d != dof}
        ms = [D.muscle(desc, n) for n in self.names]
        self.f0_ref = np.array([D.HOLZBAUR_2005[n][1] for n in self.names])  # published F0 (N)
        self.l_o = np.array([m["l_o_m"] for m in ms])
        self.sign = np.sign([m["r_m"] for m in ms])
        r_cm = [sorted(abs(v) * 100 for v in bounds_for(desc, n)[0]["r_m"]) for n in self.names]
        q_lo, q_hi = rest_angle_bounds(desc, dof)
        self.lo = np.array([F0_BOUNDS[0]] * 2 + [LMR_BOUNDS[0]] * 2 + [r[0] for r in r_cm] + [q_lo])
        self.hi = np.array([F0_BOUNDS[1]] * 2 + [LMR_BOUNDS[1]] * 2 + [r[1] for r in r_cm] + [q_hi])
        self.evaluations = 0

    def x_of(self, desc):
        ms = [D.muscle(desc, n) for n in self.names]
        return np.array([ms[0]["F0_N"] / self.f0_ref[0], ms[1]["F0_N"] / self.f0_ref[1],
                         ms[0]["l_mr_m"] / self.l_o[0], ms[1]["l_mr_m"] / self.l_o[1],
                         abs(ms[0]["r_m"]) * 100, abs(ms[1]["r_m"]) * 100, D.dof(desc, self.dof)["rest_angle_rad"]])

    def write(self, desc, x):
        """Put parameter vector ``x`` into ``desc`` (in place)."""
        for j, n in enumerate(self.names):
            m = D.muscle(desc, n)
            m["F0_N"] = float(x[j] * self.f0_ref[j])
            m["l_mr_m"] = float(x[2 + j] * self.l_o[j])
            m["r_m"] = float(self.sign[j] * x[4 + j] / 100)
        D.dof(desc, self.dof)["rest_angle_rad"] = float(x[6])
        return desc

    def simulate(self, X):
        """Joint angle b (k x T) for the k parameter columns of X (7 x k)."""
        k = X.shape[1]
        while len(self.pool) < k:
            self.pool.append(copy.copy(self.model))
        for col in range(k):
            x = X[:, col]
            for j, n in enumerate(self.names):
                Mo.set_muscle(self.pool[col], {"name": n, "F0_N": x[j] * self.f0_ref[j], "l_o_m": self.l_o[j],
                                               "l_mr_m": x[2 + j] * self.l_o[j], "r_m": self.sign[j] * x[4 + j] / 100},
                              x[6], self.desc["muscle_curve"]["range"])
        ctrl = np.broadcast_to(self.a, (k,) + self.a.shape)
        q = S.simulate_batch(self.model, ctrl, self.rate_hz, q0=self.q_target[0], threads=self.threads,
                             kinematic=self.kin, models=self.pool[:k])
        self.evaluations += k
        return q[:, :, self.b]

    def residual(self, X):
        X = np.atleast_2d(X.T).T if X.ndim == 1 else X
        qb = self.simulate(X)
        res = qb - self.q_target[None, :, self.b]
        res[~np.isfinite(res)] = FAIL_RESIDUAL_RAD
        return np.clip(res, -FAIL_RESIDUAL_RAD, FAIL_RESIDUAL_RAD).T  # (T x k)


def _starts(problem, x0, starts, scatter, rng):
    """Scatter search: ``scatter`` seeded candidates around x0 (F0 x e^U(-1,1), l_mr/l_o
    uniform in its bounds, r x e^U(-0.7,0.7), q_r + U(-1,1) rad), simulated in one batch with
    x0; the ``starts`` of lowest cost are the local solver's starts, best first."""
    X = np.repeat(x0[:, None], scatter + 1, axis=1)
    n = scatter
    X[:2, 1:] *= np.exp(rng.uniform(-1.0, 1.0, (2, n)))
    X[2:4, 1:] = rng.uniform(*LMR_BOUNDS, (2, n))
    X[4:6, 1:] *= np.exp(rng.uniform(-0.7, 0.7, (2, n)))
    X[6, 1:] += rng.uniform(-1.0, 1.0, n)
    X = np.clip(X, problem.lo[:, None], problem.hi[:, None])
    cost = np.sum(problem.residual(X) ** 2, axis=0)
    return [X[:, i] for i in np.argsort(cost, kind="stable")[:starts]]


def full_r2(desc, a, q_target, rate_hz=100.0):
    """r^2 per DoF of the full muscle-driven arm ``desc`` driven by excitations a (T x 6)."""
    res = S.simulate(Mo.build_model(desc), a, rate_hz=rate_hz, q0=q_target[0])
    if not np.all(np.isfinite(res.q)):
        return {d: float("-inf") for d in D.DOFS}
    return S.r2(res.q, q_target)


def adapt(desc, W, C, q_target, rate_hz=100.0, starts=4, seed=0, dofs=D.DOFS, threads=2, max_iter=15,
          tol_r2=0.9999, scatter=48):
    """Adapt [F0, l_mr, r, q_r] per DoF (Eq 4.8) so that the synergies W (6 x N), C (N x T at
    ``rate_hz`` Hz) reproduce ``q_target`` (T x 3 rad: shoulder, elbow, wrist; the throw starts
    at rest at q_target[0]). Per DoF, a seeded scatter search (``scatter`` candidates, one
    batch) picks ``starts`` starts for the local solver (``max_iter`` iterations each); the
    remaining starts are skipped once the DoF's isolated r^2 reaches ``tol_r2``.
    Returns :data:`AdaptResult`."""
    t_start = time.perf_counter()
    D.validate(desc)
    q_target = np.asarray(q_target, dtype=float)
    a = S.activations_from_synergies(W, C)
    if q_target.shape != (a.shape[0], 3) or not np.all(np.isfinite(q_target)):
        raise SynergistError(f"adapt: target angles of shape {q_target.shape} must be finite and {a.shape[0]} x 3 (T x DoF)")
    if not isinstance(starts, int) or starts < 1:
        raise SynergistError(f"adapt: starts = {starts!r} must be a positive integer")
    for d in dofs:
        if d not in D.DOFS:
            raise SynergistError(f"adapt: unknown DoF {d!r} (choose from {', '.join(D.DOFS)})")
    rng = np.random.default_rng(seed)
    out = copy.deepcopy(desc)
    out["settings"].pop("servo_dofs", None)
    start = copy.deepcopy(out)
    r2_before = full_r2(out, a, q_target, rate_hz)
    per_dof = {}
    for d in dofs:
        problem = _DofProblem(out, d, a, q_target, rate_hz, threads)
        x0 = np.clip(problem.x_of(out), problem.lo, problem.hi)  # a start outside its range moves onto it
        y = q_target[:, problem.b]
        r2_iso = lambda cost: metrics.r2_from_sse(cost, y)  # noqa: E731 - the DoF's isolated r^2
        best_x, best_cost, tried, solver = x0, np.inf, 0, []
        cost_before = float(np.sum(problem.residual(x0[:, None]) ** 2))
        r2_iso_before = r2_iso(cost_before)
        inits = [] if r2_iso_before >= tol_r2 else _starts(problem, x0, starts, scatter, rng)
        if not inits:  # already good enough: keep the given parameters
            best_cost = cost_before
        for x_init in inits:
            tried += 1
            log = io.StringIO()
            x, _ = mujoco.minimize.least_squares(x_init, problem.residual, bounds=[problem.lo, problem.hi],
                                                 max_iter=max_iter, verbose=mujoco.minimize.Verbosity.FINAL,
                                                 output=log, eps=1e-6)
            cost = float(np.sum(problem.residual(x[:, None]) ** 2))
            solver.append({"cost_rad2": cost, **_stop(log.getvalue())})
            if cost < best_cost:
                best_x, best_cost = x, cost
            if r2_iso(best_cost) >= tol_r2:
                break
        problem.write(out, best_x)
        per_dof[d] = {"r2_isolated_before": r2_iso_before, "r2_isolated_after": r2_iso(best_cost),
                      "cost_rad2": best_cost, "starts": tried, "rollouts": problem.evaluations,
                      "solver": solver,
                      "params": {"rest_angle_rad": float(best_x[6]),
                                 **{n: {k: D.muscle(out, n)[k] for k in ("F0_N", "l_mr_m", "r_m")}
                                    for n in problem.names}}}
    r2_after = full_r2(out, a, q_target, rate_hz)
    return AdaptResult(out, r2_before, r2_after, time.perf_counter() - t_start, seed, per_dof,
                       parameter_table(start, out, dofs))


def _stop(text):
    """{iterations, reason} from mujoco.minimize's final line ("Terminated after N iterations: why.")."""
    m = re.search(r"Terminated after (\d+) iterations: ([^.]*)", text)
    return {"iterations": int(m.group(1)), "reason": m.group(2).strip()} if m else \
        {"iterations": None, "reason": " ".join(text.split()) or "unknown"}
