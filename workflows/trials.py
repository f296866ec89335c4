"""One throw or a set of throws through the arm, arrays in, JSON-ready dicts out (bpy-free).

:func:`rows_for_muscles` puts a W's rows (named by EMG names or m1..m6) into m1..m6 order;
:func:`simulate_trials` drives the arm with synergies and scores r^2 per DoF against the
targets; :func:`adapt_trial` adapts the muscle parameters (thesis Eq 4.8) to one throw, from
the arm :func:`start_arm` gives; :func:`read_arm` reads an arm description file. The
``simulate``, ``adapt`` and ``optimise`` verbs and the demo call these.
"""

import time

import numpy as np

from ..errors import SynergistError


def read_arm(path=None):
    """The validated arm description of the JSON file ``path``; the default arm when ``path``
    is empty or None. Unreadable or invalid: a one-line ``SynergistError`` naming the file/field."""
    from ..analysis.json_file import read_json
    from ..sim.thesis import description

    return description.validate(read_json(path, "arm description")) if path else description.default_description()


def rows_for_muscles(W, names, path):
    """Reorder W's rows (named by EMG names or m1..m6) into m1..m6 order
    (``sim.thesis.arm.rows_for_muscles``; ``path`` names the file in the error)."""
    from ..sim.thesis.arm import rows_for_muscles as rows

    return rows(W, names, path)


def simulate_trials(desc, W, trials, rate_hz=100.0, threads=2):
    """Simulate every trial {name, C (N x T), q (T x 3) rad} from rest at its first target pose.

    Returns a JSON-ready dict: per-trial r^2 per DoF, the mean r^2 per DoF, the single-throw
    wall time (s, median over the trials) and realtime factor, and the batched throughput
    (physics steps/s) of all trials in one ``simulate_batch``.
    """
    from ..sim.thesis import model, simulate
    from . import report as Rp
    from ..sim.thesis.description import DOFS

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


def start_arm(desc, perturb=0.0, seed=0):
    """The arm an adaptation starts from: ``desc`` with every F0, l_mr, r, q_r moved by the
    fraction ``perturb`` in [0, 1) (signs seeded by ``seed``; ``sim.thesis.adapt.perturb``), the demo's
    start; ``desc`` itself when ``perturb`` is 0."""
    from ..sim.thesis import adapt

    if not (isinstance(perturb, (int, float)) and 0.0 <= perturb < 1.0):
        raise SynergistError(f"adapt: --perturb {perturb!r} must be in [0, 1)")
    return adapt.perturb(desc, perturb, seed=seed) if perturb else desc


def adapt_trial(desc, W, C, q, rate_hz=100.0, perturb=0.0, starts=None, seed=0, threads=2, max_iter=None,
                scatter=None):
    """Adapt ``desc`` (started from :func:`start_arm`: perturbed by ``perturb``, seeded) to one
    throw: synergies W (6 x N), C (N x T), target angles q (T x 3) rad at ``rate_hz`` (Hz);
    ``starts`` / ``max_iter`` / ``scatter`` as ``sim.thesis.adapt.adapt`` (None: ``defaults.ADAPT``).
    Returns (adapted desc, JSON-ready dict)."""
    from .. import defaults
    from ..sim.thesis import adapt

    A = defaults.ADAPT
    starts = A["starts"] if starts is None else starts
    max_iter = A["max_iter"] if max_iter is None else max_iter
    scatter = A["scatter"] if scatter is None else scatter
    start = start_arm(desc, perturb, seed)
    res = adapt.adapt(start, W, C, q, rate_hz=rate_hz, starts=starts, seed=seed, threads=threads,
                      max_iter=max_iter, scatter=scatter)
    return res.desc, {"r2_before": res.r2_before, "r2_after": res.r2_after, "seconds": res.seconds,
                      "seed": res.seed, "perturb": perturb, "starts": starts, "max_iter": max_iter,
                      "scatter": scatter, "per_dof": res.per_dof, "parameters": res.parameters,
                      "on_bounds": adapt.on_bounds(res.parameters)}
