"""Physiological adaptation of MyoArm: bounded scalings per muscle group (bpy-free).

The published muscles (myo-sim's MuJoCo ``<muscle>`` actuators) are described by F0
(``gainprm[2]``, N), their normalised operating range (``gainprm[0:2]``) and the actuator
``lengthrange`` (m). MuJoCo's optimal fibre length is l_o = (lr_1 - lr_0) / (range_1 - range_0)
and the rigid tendon's length (the musculotendon length at zero fibre length) is
l_t = lr_0 - range_0 l_o. Per muscle group (:data:`GROUPS`) two scalings are fitted:

- ``F0 x``: every F0 of the group times s_F, within :data:`F0_BOUNDS` = 0.5-2 x published;
- ``l_o x``: every optimal fibre length times s_l with the tendon length fixed (lr_i =
  l_t + range_i s_l l_o), within :data:`LO_BOUNDS` = 0.8-1.2 x published (the thesis's
  bounds on l_mr / l_o, Eq 4.8).

Objective: sum over DoF b of w_b / (T s_b^2) sum_t (q_b(t) - q*_b(t))^2 (s_b the spread of
the target; so the cost reads sum_b w_b (1 - r^2_b)) + ``reg`` sum (log s)^2, a small pull
towards the published values. Solver: ``mujoco.minimize.least_squares`` (bounded
Levenberg-Marquardt) whose finite-difference Jacobian evaluates all perturbed scalings in
one batched ``mujoco.rollout`` over per-candidate model copies. Deterministic (no random
start; the seed is recorded only). The report lists every fitted value beside the
published one and flags every scaling that ends on a bound.
"""

import copy
import io
import time
from dataclasses import dataclass, field

import mujoco
import mujoco.minimize
import numpy as np

from ...errors import Cancelled, SynergistError
from . import simulate as MS
from .optimise import MIN_SPREAD_RAD
from .spec import DOFS

F0_BOUNDS = (0.5, 2.0)
LO_BOUNDS = (0.8, 1.2)
BOUND_TOL = 1e-3  # a scaling within this of a bound "hits" it

GROUPS = {
    "deltoid_anterior": ("DELT1",),
    "deltoid_middle": ("DELT2",),
    "deltoid_posterior": ("DELT3",),
    "supraspinatus": ("SUPSP",),
    "infraspinatus_teres_minor": ("INFSP", "TMIN"),
    "subscapularis": ("SUBSC",),
    "pectoralis_clavicular": ("PECM1", "CORB"),
    "pectoralis_sternal": ("PECM2", "PECM3"),
    "latissimus_teres_major": ("LAT1", "LAT2", "LAT3", "TMAJ"),
    "elbow_flexors": ("BIClong", "BICshort", "BRA", "BRD"),
    "triceps_long": ("TRIlong",),
    "elbow_extensors": ("TRIlat", "TRImed", "ANC"),
    "forearm_rotators": ("SUP", "PT", "PQ"),
    "wrist_flexors": ("FCR", "FCU", "PL", "FDS2", "FDS3", "FDS4", "FDS5", "FDP2", "FDP3", "FDP4", "FDP5", "FPL"),
    "wrist_extensors": ("ECRL", "ECRB", "ECU", "EDC2", "EDC3", "EDC4", "EDC5", "EDM", "EIP", "EPL", "EPB", "APL"),
}


def published(model):
    """{muscle: {"F0_N", "l_o_m", "l_t_m"}} of a compiled (unadapted) MyoArm."""
    inf = MS.info(model)
    out = {}
    for a, name in zip(inf.muscles, inf.muscle_names):
        r0, r1, f0 = model.actuator_gainprm[a, :3]
        lr0, lr1 = model.actuator_lengthrange[a]
        l_o = (lr1 - lr0) / (r1 - r0)
        out[name] = {"F0_N": float(f0), "l_o_m": float(l_o), "l_t_m": float(lr0 - r0 * l_o)}
    return out


def groups_of(model):
    """{group: [actuator ids]} of the groups present in ``model`` (others dropped)."""
    inf = MS.info(model)
    ids = dict(zip(inf.muscle_names, inf.muscles))
    out = {g: [ids[m] for m in ms if m in ids] for g, ms in GROUPS.items()}
    return {g: v for g, v in out.items() if v}


def apply(model, scalings, reference=None):
    """Set the group scalings {group: (F0 x, l_o x)} on ``model`` in place, relative to
    ``reference`` (a :func:`published` dict; default the model's own current values)."""
    ref = reference or published(model)
    inf = MS.info(model)
    name_of = dict(zip(inf.muscles, inf.muscle_names))
    grp = groups_of(model)
    for g, (sf, sl) in scalings.items():
        if g not in grp:
            raise SynergistError(f"myoarm adaptation: no muscle group {g!r} (groups: {', '.join(grp)})")
        for a in grp[g]:
            p = ref[name_of[a]]
            r0, r1 = model.actuator_gainprm[a, :2]
            model.actuator_gainprm[a, 2] = p["F0_N"] * sf
            model.actuator_biasprm[a, 2] = p["F0_N"] * sf
            l_o = p["l_o_m"] * sl
            model.actuator_lengthrange[a] = (p["l_t_m"] + r0 * l_o, p["l_t_m"] + r1 * l_o)
    return model


@dataclass
class AdaptResult:
    scalings: dict            # group -> (F0 x, l_o x)
    model: object             # adapted copy of the model
    r2_before: dict
    r2_after: dict
    cost_before: float
    cost_after: float
    seconds: float
    iterations: int
    rollouts: int
    seed: int
    report: dict = field(default_factory=dict)


def _report(model, ref, scal):
    grp = groups_of(model)
    inf = MS.info(model)
    name_of = dict(zip(inf.muscles, inf.muscle_names))
    rows, hits = [], []
    for g, (sf, sl) in scal.items():
        hit = []
        for what, v, (lo, hi) in (("F0", sf, F0_BOUNDS), ("l_o", sl, LO_BOUNDS)):
            if v <= lo + BOUND_TOL:
                hit.append(f"{what} x at its lower bound {lo:g}")
            if v >= hi - BOUND_TOL:
                hit.append(f"{what} x at its upper bound {hi:g}")
        hits += [f"{g}: {h}" for h in hit]
        rows.append({"group": g, "F0_scale": float(sf), "l_o_scale": float(sl),
                     "F0_bounds": list(F0_BOUNDS), "l_o_bounds": list(LO_BOUNDS), "bound_hit": hit,
                     "muscles": [{"muscle": name_of[a], "F0_N_published": ref[name_of[a]]["F0_N"],
                                  "F0_N_fitted": float(model.actuator_gainprm[a, 2]),
                                  "l_o_m_published": ref[name_of[a]]["l_o_m"],
                                  "l_o_m_fitted": ref[name_of[a]]["l_o_m"] * float(sl)} for a in grp[g]]})
    return {"groups": rows, "bounds_hit": hits}


def adapt(model, u, q_target, rate_hz=100.0, q0=None, base=None, weights=None, groups=None, reg=1e-3,
          max_iter=10, threads=2, seed=0, frames=None, progress=None, cancel=None):
    """Fit the group scalings so that excitations ``u`` (T x muscles, e.g. from the muscle
    map) reproduce ``q_target`` (T x 7 rad) on ``model`` (a compiled MyoArm, not changed).
    ``weights``: per DoF (dict; default 1 each, 0 for a constant target); ``groups``: the
    groups to fit (default all present); ``frames``: the frames that count (default those
    where all targets are finite); ``q0``: initial pose (default the first such frame's); ``base``: the trunk trajectory;
    ``progress(fraction, message)`` after each solver iteration; ``cancel() -> bool`` checked
    before every batch of rollouts (raises errors.Cancelled). Returns :class:`AdaptResult`."""
    t0 = time.perf_counter()
    u = np.asarray(u, dtype=float)
    q_target = np.asarray(q_target, dtype=float)
    idx = np.flatnonzero(np.all(np.isfinite(q_target), axis=1)) if frames is None else np.asarray(frames, dtype=int)
    if q_target.shape != (u.shape[0], len(DOFS)) or idx.size < 2 or not np.all(np.isfinite(q_target[idx])):
        raise SynergistError(f"myoarm adaptation: targets of shape {q_target.shape} must be "
                             f"{u.shape[0]} x {len(DOFS)} (T x DoF, rad), finite on the frames used")
    ref = published(model)
    present = groups_of(model)
    groups = list(present) if groups is None else list(groups)
    for g in groups:
        if g not in present:
            raise SynergistError(f"myoarm adaptation: no muscle group {g!r} (groups: {', '.join(present)})")
    w = np.array([(weights or {}).get(d, 1.0) for d in DOFS], dtype=float)
    spread = q_target[idx].std(axis=0)
    w[spread < 1e-6] = 0.0
    row = np.sqrt(w / len(idx)) / np.maximum(spread, MIN_SPREAD_RAD)  # as the key optimisation
    q0 = q_target[idx[0]] if q0 is None else q0
    ng = len(groups)
    lo = np.r_[[F0_BOUNDS[0]] * ng, [LO_BOUNDS[0]] * ng]
    hi = np.r_[[F0_BOUNDS[1]] * ng, [LO_BOUNDS[1]] * ng]
    pool = []
    counter = {"rollouts": 0}

    def models_for(X):
        while len(pool) < X.shape[1]:
            pool.append(copy.copy(model))
        for b in range(X.shape[1]):
            apply(pool[b], {g: (X[i, b], X[ng + i, b]) for i, g in enumerate(groups)}, ref)
        return pool[:X.shape[1]]

    def residual(X):
        if cancel is not None and cancel():
            raise Cancelled()
        X = np.asarray(X, dtype=float).reshape(2 * ng, -1)
        ms = models_for(X)
        q = MS.run(model, np.broadcast_to(u, (X.shape[1],) + u.shape), rate_hz, q0, None, base,
                   threads=threads, models=ms)[0]
        counter["rollouts"] += X.shape[1]
        err = (q[:, idx] - q_target[None, idx]) * row
        err[~np.isfinite(err)] = 10.0
        r = np.concatenate([err.transpose(0, 2, 1).reshape(X.shape[1], -1),
                            np.sqrt(reg) * np.log(X.T)], axis=1)
        return r.T

    x0 = np.ones(2 * ng)
    r_0 = residual(x0[:, None])[:, 0]
    def on_iter(trace):
        if progress is not None:
            progress(min(1.0, (len(trace) - 1) / max(max_iter, 1)),
                     f"iteration {len(trace) - 1}: objective {float(trace[-1].objective):.4g}")

    x, trace = mujoco.minimize.least_squares(x0, residual, bounds=[lo, hi], max_iter=max_iter, verbose=0,
                                             output=io.StringIO(), eps=1e-4, iter_callback=on_iter)
    r_x = residual(x[:, None])[:, 0]
    if r_x @ r_x > r_0 @ r_0:
        x, r_x = x0, r_0
    scal = {g: (float(x[i]), float(x[ng + i])) for i, g in enumerate(groups)}
    adapted = apply(copy.copy(model), scal, ref)
    q_b = MS.run(model, u[None], rate_hz, q0, None, base, threads=0)[0][0]
    q_a = MS.run(adapted, u[None], rate_hz, q0, None, base, threads=0)[0][0]
    return AdaptResult(scal, adapted, MS.r2(q_b[idx], q_target[idx]), MS.r2(q_a[idx], q_target[idx]), float(r_0 @ r_0),
                       float(r_x @ r_x), time.perf_counter() - t0, max(len(trace) - 1, 0), counter["rollouts"],
                       int(seed), _report(adapted, ref, scal))
