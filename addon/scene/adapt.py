"""Muscle-parameter adaptation (thesis Eq 4.8, ``sim.thesis.adapt.adapt``) from the Blender scene.

:func:`gather` (main thread): the model description (the adapted one if any, else from the
rig), W(t), C and the target angles at the simulation samples; :func:`compute` (bpy-free):
the adaptation; :func:`apply` (main thread): stores the adapted description as JSON in
``scene.synergist_sim.adapted_desc`` (so Simulate, Optimise and Export use it), records r^2
before/after and re-simulates. :func:`reset` returns to the model built from the rig.
"""

import json
from collections import namedtuple

import numpy as np

from . import backups, simulate as simulate_scene
from ...errors import SynergistError
from ..jobs import as_progress
from ..props import preferences
from ...sim.thesis import description as sim_desc
from ..props import settings

AdaptInputs = namedtuple("AdaptInputs", "sim q_target starts seed dofs threads")


def gather(scene, dofs=None):
    s = settings(scene).sim
    if s.model == "myoarm":  # MyoArm: addon/scene/arms/myoarm/adapt.py
        from .arms.myoarm import adapt as adapt_myoarm

        return adapt_myoarm.gather(scene)
    inp = simulate_scene.gather(scene)
    if inp.q_target is None:
        raise SynergistError(f"scene {scene.name}: no target Action to adapt the muscles to")
    q = np.column_stack([np.interp(inp.sim_frames, inp.frames, inp.q_target[:, j]) for j in range(3)])
    return AdaptInputs(inp, q, int(s.adapt_starts), int(s.adapt_seed), tuple(dofs or sim_desc.DOFS),
                       preferences.worker_threads())


def compute(inp, progress=None, max_iter=None):
    """Adapt per DoF (bpy-free; ``max_iter`` default 40 on the thesis arm, MyoArm's
    ``adapt_myoarm.MAX_ITER``); raises errors.Cancelled when ``progress`` is cancelled
    (checked between DoFs)."""
    if getattr(inp, "kind", "thesis") == "myoarm":
        from .arms.myoarm import adapt as adapt_myoarm

        return adapt_myoarm.compute(inp, progress, max_iter)
    from ...sim.thesis import adapt as sim_adapt

    progress = as_progress(progress)
    max_iter = 40 if max_iter is None else max_iter
    desc, results = inp.sim.desc, []
    for k, dof in enumerate(inp.dofs):
        progress(k / len(inp.dofs), f"adapting the {dof}")
        res = sim_adapt.adapt(desc, inp.sim.W, inp.sim.C, inp.q_target, rate_hz=inp.sim.rate_hz,
                              starts=inp.starts, seed=inp.seed, dofs=(dof,), max_iter=max_iter,
                              threads=inp.threads)
        desc = res.desc
        results.append(res)
    progress(1.0, "done")
    first, last = results[0], results[-1]
    return sim_adapt.AdaptResult(desc, first.r2_before, last.r2_after, sum(r.seconds for r in results),
                                 inp.seed, {k: v for r in results for k, v in r.per_dof.items()})


def apply(scene, inp, res):
    """Store the adapted model and re-simulate; returns the sim Action."""
    if getattr(inp, "kind", "thesis") == "myoarm":
        from .arms.myoarm import adapt as adapt_myoarm

        return adapt_myoarm.apply(scene, inp, res)
    s = settings(scene).sim
    s.adapted_desc = json.dumps(res.desc)
    s.adapt_r2_before = [res.r2_before[d] for d in sim_desc.DOFS]
    s.adapt_r2_after = [res.r2_after[d] for d in sim_desc.DOFS]
    if s.sim_action is not None:  # the re-simulation replaces the sim Action's arm curves
        backups.stash(s.sim_action, "Adapt", "OBJECT")
    action, _ = simulate_scene.simulate_scene(scene)
    return action


def adapt_scene(scene, dofs=None, max_iter=None):
    """Gather, adapt and apply synchronously (headless). Returns (sim Action, AdaptResult)."""
    inp = gather(scene, dofs)
    res = compute(inp, max_iter=max_iter)
    return apply(scene, inp, res), res


def reset(scene):
    """Forget the adapted model (back to the one built from the rig; MyoArm: the published muscles)."""
    settings(scene).sim.adapted_desc = ""
    settings(scene).sim.myoarm_scalings = ""
