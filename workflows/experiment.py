"""The thesis experiment on real targets: simulate, adapt, optimise (bpy-free).

The work behind ``synergist simulate|adapt|optimise --targets FILE`` (an angles.csv or a C3D,
``sim.thesis.targets``) with ``--synergies FILE`` or ``--emg FILE`` for the drive (``workflows.drive``):
arrays in, JSON-ready dicts out; the verbs only parse, call and print.

- Time: the drive's samples (the envelope rate, from its ``t0_s``) are the simulation's; the
  targets are interpolated onto them (seconds). The arm starts at rest at the first target
  pose (as in ``sim.thesis.adapt``; pick a ``--window`` that starts still).
- No demo default applies: no perturbation of the arm, no clipping of C (``workflows.drive``: W's
  model rows unit norm, C scaled with them, said in the report), real curves as the start.
- Reports: Table 4.2 rows beside the thesis's, the trajectories (also written as a CSV beside
  the JSON by the verbs), the r^2 definition, each solver's stop (iterations, reason), the
  settings with the shared defaults (``defaults.py``).
"""

import copy
import time
from dataclasses import dataclass

import numpy as np

from .. import defaults
from ..errors import SynergistError
from ..sim.thesis import description as D
from . import drive as Dr
from . import report as Rp
from ..sim.thesis import targets as Tg


@dataclass
class Inputs:
    """A drive and its targets on the same samples: q (T x 3) rad at drive.times_s."""

    drive: Dr.Drive
    targets: Tg.ArmTargets
    q: np.ndarray

    @property
    def t_s(self):
        return self.drive.times_s

    def report(self):
        return {"drive": self.drive.report(), "targets": self.targets.report(),
                "span_s": [float(self.t_s[0]), float(self.t_s[-1])], "n_samples": int(len(self.t_s))}


def load_inputs(targets, synergies=None, emg=None, trial=None, muscle_map=None, window=None,
                side="auto", markers=None, shoulder="elevation", desc=None):
    """:class:`Inputs` from ``--targets`` with ``--synergies`` or ``--emg``; ``window`` (start,
    stop) in s (either None); ``muscle_map`` {m: EMG name or None} or its text form;
    ``shoulder`` the anatomical angle of the shoulder hinge ("elevation" or "flexion",
    ``analysis.angles.thesis_targets``); ``desc`` the arm whose joint ranges are checked."""
    if (synergies is None) == (emg is None):
        raise SynergistError("--targets needs the drive: give --synergies FILE or --emg FILE (one of them)")
    if isinstance(muscle_map, str) or muscle_map is None:
        muscle_map = Dr.parse_muscle_map(muscle_map)
    drv = Dr.from_synergies(synergies, trial, muscle_map) if synergies is not None \
        else Dr.from_emg(emg, muscle_map)
    start, stop = window if window is not None else (None, None)
    if start is not None or stop is not None:
        drv = drv.window(start, stop)
    tg = Tg.load(targets, side=side, markers=markers, shoulder=shoulder, desc=desc)
    return Inputs(drv, tg, Tg.on_samples(tg, drv.times_s))


def _simulate(desc, inp, C=None):
    from ..sim.thesis import model as Mo
    from ..sim.thesis import simulate as S

    a = S.activations_from_synergies(inp.drive.W, inp.drive.C if C is None else C)
    res = S.simulate(Mo.build_model(desc), a, rate_hz=inp.drive.rate_hz, q0=inp.q[0])
    return res.q


def _r2(q_sim, q_target, idx=None):
    from ..sim.thesis import optimise

    idx = np.arange(len(q_target)) if idx is None else np.asarray(idx)
    if not np.all(np.isfinite(q_sim)):
        return {d: float("-inf") for d in D.DOFS}
    return optimise.r2_at(q_sim, idx, q_target[idx])


def simulate_real(desc, inp):
    """Simulate the arm ``desc`` driven by ``inp.drive``; r^2 per DoF vs the targets."""
    t0 = time.perf_counter()
    q = _simulate(desc, inp)
    return {"r2": _r2(q, inp.q), "r2_definition": Rp.R2_DEFINITION, "seconds": time.perf_counter() - t0,
            **inp.report(), "trajectories": Rp.trajectories(inp.t_s, q, inp.q, inp.drive.C)}


def adapt_real(desc, inp, starts=None, seed=None, max_iter=None, scatter=None, threads=2):
    """Adapt the arm (Eq 4.8, physiological bounds: ``sim.thesis.adapt``) to the real targets.
    Returns (adapted description, JSON-ready report). No perturbation: the start is ``desc``."""
    from ..sim.thesis import adapt

    A = defaults.ADAPT
    starts = A["starts"] if starts is None else starts
    seed = A["seed"] if seed is None else seed
    max_iter = A["max_iter"] if max_iter is None else max_iter
    scatter = A["scatter"] if scatter is None else scatter
    res = adapt.adapt(desc, inp.drive.W, inp.drive.C, inp.q, rate_hz=inp.drive.rate_hz, starts=starts,
                      seed=seed, threads=threads, max_iter=max_iter, scatter=scatter)
    q = _simulate(res.desc, inp)
    adapted = copy.deepcopy(res.desc)
    adapted["adapted_from"] = {k: v for k, v in copy.deepcopy(desc).items() if k != "adapted_from"}
    out = {"r2_before": res.r2_before, "r2_after": res.r2_after, "r2_definition": Rp.R2_DEFINITION,
           "seconds": res.seconds, "seed": res.seed, "perturb": 0.0,
           "settings": {"starts": starts, "max_iter": max_iter, "scatter": scatter, "seed": seed,
                        "defaults": {k: A[k] for k in ("starts", "max_iter", "scatter", "seed")}},
           "bounds": dict(adapt.PHYSIOLOGICAL_RANGES), "parameters": res.parameters,
           "on_bounds": adapt.on_bounds(res.parameters), "per_dof": res.per_dof,
           **inp.report(), "trajectories": Rp.trajectories(inp.t_s, q, inp.q, inp.drive.C)}
    return adapted, out


def split_adapted(desc):
    """(arm, arm before adaptation or None) of a description written by ``adapt --desc-out``."""
    desc = copy.deepcopy(desc)
    before = desc.pop("adapted_from", None)
    return D.validate(desc), (D.validate(before) if before is not None else None)


def optimise_real(desc, inp, desc_initial=None, key_step=None, target_step=1, reg_orig=None,
                  reg_effort=None, max_iter=None, weights=None, seed=None, threads=2,
                  allow_no_progress=False, progress=None, cancel=None):
    """Re-optimise the drive's c_i keys (keyframe method) on the arm ``desc`` so the motion hits
    the targets (every ``target_step``-th sample). ``desc_initial``: the arm before adaptation,
    for Table 4.2's first row. Returns the JSON-ready report; its ``stop`` says what stopped
    the solver (``no_progress`` when it made 0 iterations)."""
    from ..sim import keys as K
    from ..sim.thesis import model as Mo
    from ..sim.thesis import optimise
    from .reoptimise import curves_report

    O = defaults.OPTIMISE
    key_step = O["key_step"] if key_step is None else key_step
    reg_orig = O["reg_orig"] if reg_orig is None else reg_orig
    reg_effort = O["reg_effort"] if reg_effort is None else reg_effort
    max_iter = O["max_iter"] if max_iter is None else max_iter
    seed = O["seed"] if seed is None else seed
    if not isinstance(target_step, int) or target_step < 1:
        raise SynergistError(f"--target-step {target_step!r}: must be a positive whole number of frames")
    drv, T = inp.drive, inp.drive.C.shape[1]
    idx = np.arange(0, T, target_step)
    tq = inp.q[idx]
    table = []
    q_initial = None
    if desc_initial is not None:
        q_initial = _simulate(desc_initial, inp)
        table.append({"stage": "initial synergies", **_r2(q_initial, inp.q, idx)})
    q_adapted = _simulate(desc, inp)
    table.append({"stage": "after parameter adaptation" if desc_initial is not None else
                  "given arm (no adaptation)", **_r2(q_adapted, inp.q, idx)})
    kf = K.key_grid(T, key_step)
    settings = optimise.OptimiseSettings(weights=weights, reg_orig=float(reg_orig), reg_effort=float(reg_effort),
                                         max_iter=int(max_iter), threads=threads, seed=int(seed))
    res = optimise.optimise_keys(Mo.build_model(desc), drv.W, kf, drv.C[:, kf], idx, tq, settings,
                                 rate_hz=drv.rate_hz, n_frames=T, C_orig=drv.C, q0=inp.q[0],
                                 q_reference=inp.q, progress=progress, cancel=cancel)
    table.append({"stage": "after c_i optimisation (keyframes)", **res.r2_after})
    stop = Rp.stop(res.iterations, res.message, allow_no_progress)
    n = drv.W.shape[1]
    thesis = [{"stage": f"thesis: {stage}", **vals[n]} for stage, vals in Rp.THESIS_TABLE_4_2.items()
              if n in vals]
    traj = Rp.trajectories(inp.t_s, res.q, inp.q, res.C)
    traj.update({f"{d}_adapted_deg": [round(float(x), 4) for x in np.degrees(q_adapted[:, j])]
                 for j, d in enumerate(D.DOFS)})
    traj.update({f"c{i}_start": [round(float(x), 6) for x in row] for i, row in enumerate(drv.C, start=1)})
    return {
        "table_4_2": table, "thesis_table_4_2": thesis, "r2_definition": Rp.R2_DEFINITION,
        "n_synergies": int(n), "rate_hz": drv.rate_hz, "n_frames": int(T), "n_targets": int(idx.size),
        "seed": int(seed), "stop": stop,
        "keyframes": {"r2_before": res.r2_before, "r2_after": res.r2_after,
                      "r2_dense_after": res.r2_dense_after, "seconds": res.seconds,
                      "iterations": res.iterations, "rollouts": res.rollouts, "message": res.message,
                      "notes": list(res.notes), "weights": dict(res.weights),
                      "objective_before": res.objective_before, "objective_after": res.objective_after,
                      "key_frames_1based": (kf + 1).tolist(),
                      "key_values": np.round(res.key_values, 6).tolist(),
                      **curves_report(drv.C, res.C, drv.rate_hz)},
        "settings": {"key_step": key_step, "target_step": target_step, "reg_orig": reg_orig,
                     "reg_effort": reg_effort, "max_iter": max_iter, "weights": weights,
                     "perturb": 0.0, "start": "the given coefficients (not perturbed, not clipped)",
                     "defaults": {k: O[k] for k in ("key_step", "reg_orig", "reg_effort", "max_iter", "ftol")}},
        **inp.report(), "trajectories": traj,
    }
