"""One throw or a set of throws through the arm, arrays in, JSON-ready dicts out (bpy-free).

:func:`rows_for_muscles` puts a W's rows (named by EMG names or m1..m6) into m1..m6 order;
:func:`simulate_trials` drives the arm with synergies and scores r^2 per DoF against the
targets; :func:`adapt_trial` adapts the muscle parameters (thesis Eq 4.8) to one throw. The
``simulate`` and ``adapt`` verbs and the demo call these.
"""

import time

import numpy as np

from ..errors import SynergistError


def rows_for_muscles(W, names, path):
    """Reorder W's rows (named by EMG names or m1..m6) into m1..m6 order."""
    from .description import MUSCLE_EMG, MUSCLES

    by_emg = {v: k for k, v in MUSCLE_EMG.items()}
    keys = [by_emg.get(n, n) for n in names]
    missing = [m for m in MUSCLES if m not in keys]
    if missing:
        raise SynergistError(f"{path}: synergy rows {names} lack muscle(s) "
                             f"{', '.join(f'{m} ({MUSCLE_EMG[m]})' for m in missing)}")
    return W[[keys.index(m) for m in MUSCLES]]


def simulate_trials(desc, W, trials, rate_hz=100.0, threads=2):
    """Simulate every trial {name, C (N x T), q (T x 3) rad} from rest at its first target pose.

    Returns a JSON-ready dict: per-trial r^2 per DoF, the mean r^2 per DoF, the single-throw
    wall time (s, median over the trials) and realtime factor, and the batched throughput
    (physics steps/s) of all trials in one ``simulate_batch``.
    """
    from . import model, simulate
    from . import report as Rp
    from .description import DOFS

    m = model.build_model(desc)
    per_trial, seconds, trajectories = {}, [], {}
    for t in trials:
        a = simulate.activations_from_synergies(W, t["C"])
        if t["q"].shape != (a.shape[0], 3):
            raise SynergistError(f"trial {t['name']}: target angles {t['q'].shape} do not match {a.shape[0]} samples x 3")
        res = simulate.simulate(m, a, rate_hz=rate_hz, q0=t["q"][0])
        seconds.append(res.seconds)
        per_trial[t["name"]] = simulate.r2(res.q, t["q"])
        trajectories[t["name"]] = Rp.trajectories(res.t, res.q, t["q"])
    T = trials[0]["C"].shape[1]
    same_length = all(t["C"].shape[1] == T for t in trials)
    batch = {}
    if same_length and len(trials) > 1:
        ctrl = np.stack([simulate.activations_from_synergies(W, t["C"]) for t in trials])
        q0 = np.stack([t["q"][0] for t in trials])
        t0 = time.perf_counter()
        simulate.simulate_batch(m, ctrl, rate_hz=rate_hz, q0=q0, threads=threads)
        wall = time.perf_counter() - t0
        steps = len(trials) * (T - 1) * round(1.0 / (rate_hz * m.opt.timestep))
        batch = {"batch_trials": len(trials), "batch_seconds": wall, "batch_steps_per_s": steps / wall,
                 "threads": threads}
    throw_s = (T - 1) / rate_hz
    median_s = float(np.median(seconds))
    return {"r2": {d: float(np.mean([r[d] for r in per_trial.values()])) for d in DOFS},
            "r2_min": {d: float(np.min([r[d] for r in per_trial.values()])) for d in DOFS},
            "trials": per_trial, "throw_seconds": throw_s, "sim_seconds_median": median_s,
            "realtime_factor": throw_s / median_s, **batch,
            "r2_definition": Rp.R2_DEFINITION, "trajectories": trajectories}


def adapt_trial(desc, W, C, q, rate_hz=100.0, perturb=0.0, starts=4, seed=0, threads=2):
    """Adapt ``desc`` (optionally perturbed by ``perturb``, seeded) to one throw: synergies
    W (6 x N), C (N x T), target angles q (T x 3) rad. Returns (adapted desc, JSON-ready dict)."""
    from . import adapt

    if not 0.0 <= perturb < 1.0:
        raise SynergistError(f"adapt: --perturb {perturb!r} must be in [0, 1)")
    start = adapt.perturb(desc, perturb, seed=seed) if perturb else desc
    res = adapt.adapt(start, W, C, q, rate_hz=rate_hz, starts=starts, seed=seed, threads=threads)
    return res.desc, {"r2_before": res.r2_before, "r2_after": res.r2_after, "seconds": res.seconds,
                      "seed": res.seed, "perturb": perturb, "starts": starts, "per_dof": res.per_dof,
                      "parameters": res.parameters, "on_bounds": adapt.on_bounds(res.parameters)}
