"""Adapt MyoArm's muscles to the keyed arm poses (``settings.model = "myoarm"``).

addon/scene/adapt.py looks this room up. The bounded group scalings of ``sim.myoarm.adapt``
(F0 x 0.5-2, l_o x 0.8-1.2 of the published values, per muscle group) are fitted so that the
synergies' a = W c, on the model Simulate bakes and from the same start and trunk, reproduce
the target Action's keyed arm poses (the targets and DoF weights of Optimise:
``optimise_myoarm.targets`` / ``dof_weights``).

- :func:`gather` (main thread), :func:`compute` (bpy-free; progress per solver iteration,
  Esc cancels before the next batch of rollouts; always from the published muscles),
- :func:`store` (main thread): the scalings as JSON in ``myoarm_scalings`` (what
  ``simulate_myoarm.arm`` builds the adapted model from, so Simulate, Live and Optimise use
  it), r^2 of the panel's shoulder / elbow / wrist rows; addon/scene/adapt.py then backs up the
  sim Action and re-simulates, and :func:`note` writes the full report (every fitted value
  beside the published one, bounds hit, r^2 of all seven DoF) on the new sim Action. *Reset
  Muscles* clears the scalings.
"""

import json
from collections import namedtuple

import numpy as np

from . import optimise as optimise_myoarm
from ....props import preferences, settings

MAX_ITER = 6  # solver iterations (each one difference Jacobian: 2 x groups + 1 throws)
REPORT_KEY = "synergist_adapt_report"

AdaptMyoInputs = namedtuple("AdaptMyoInputs", "kind sim target_idx target_angles weights max_iter threads seed")
AdaptMyoInputs.__doc__ = ("sim: simulate_myoarm.MyoInputs; target_idx (M,) samples; target_angles {ISB dof: (M,) "
                          "rad}; weights {MyoArm dof: w}; max_iter, threads, seed (recorded).")


def gather(scene, inp, dofs=None):
    """Adaptation inputs from MyoArm's simulation inputs ``inp`` (main thread): all seven DoF, weighed
    by the Optimisation panel's rows (``dofs``, the thesis arm's per-DoF passes, is not used)."""
    s = settings(scene).sim
    idx, ang = optimise_myoarm.targets(scene, inp)
    return AdaptMyoInputs("myoarm", inp, idx, ang, optimise_myoarm.dof_weights(s), MAX_ITER,
                          preferences.worker_threads(), int(s.adapt_seed))


def compute(inp, progress=None, max_iter=None):
    """Fit the group scalings (bpy-free); returns ``sim.myoarm.adapt.AdaptResult``."""
    from ....jobs import as_progress
    from .....sim.myoarm import adapt as MA, targets as Tg

    progress = as_progress(progress)
    progress(0.0, "MyoArm: building the model")
    a, mm, base, weights, _ = optimise_myoarm.model_inputs(inp.sim._replace(scalings=""), inp.weights)
    q, _ = Tg.coordinates(a.model, inp.target_angles)
    qt = np.full((inp.sim.C.shape[1], q.shape[1]), np.nan)
    qt[inp.target_idx] = q
    u = mm.excitations(inp.sim.W, inp.sim.C)
    return MA.adapt(a.model, u, qt, inp.sim.rate_hz, q0=np.zeros(q.shape[1]), base=base, weights=weights,
                    max_iter=inp.max_iter if max_iter is None else int(max_iter), threads=inp.threads,
                    seed=inp.seed, frames=inp.target_idx,
                    progress=lambda f, m: progress(0.05 + 0.95 * f, f"MyoArm adaptation, {m}"),
                    cancel=progress.cancelled)


def store(scene, inp, res):
    """Keep the fitted scalings and the panel rows' r^2 before/after in the scene (main thread)."""
    s = settings(scene).sim
    s.myoarm_scalings = json.dumps({g: [f, l] for g, (f, l) in res.scalings.items()})
    s.adapt_r2_before = [res.r2_before.get(d, float("nan")) for d in optimise_myoarm.SHOWN]
    s.adapt_r2_after = [res.r2_after.get(d, float("nan")) for d in optimise_myoarm.SHOWN]


def note(action, res):
    """The full report of the fit on the re-simulated sim ``action``."""
    action[REPORT_KEY] = json.dumps({"model": "myoarm", "r2_before": res.r2_before, "r2_after": res.r2_after,
                                     "cost_before": res.cost_before, "cost_after": res.cost_after,
                                     "parameters": res.report, "iterations": res.iterations,
                                     "seconds": res.seconds, "seed": res.seed}, indent=1)
