"""Muscle-parameter adaptation of the thesis arm (Eq 4.8, ``sim.thesis.adapt.adapt``), the room
addon/scene/adapt.py looks up.

:func:`gather` (main thread): the simulation inputs and the target angles at the simulation
samples; :func:`compute` (bpy-free): the adaptation, DoF by DoF; :func:`store` (main thread):
the adapted description as JSON in ``scene.synergist_sim.adapted_desc`` (so Simulate, Optimise
and Export use it) and r^2 before/after; addon/scene/adapt.py then re-simulates.
"""

import json
from collections import namedtuple

import numpy as np

from ....jobs import as_progress
from ....props import preferences, settings
from .....errors import SynergistError
from .....sim.thesis import description as sim_desc

AdaptInputs = namedtuple("AdaptInputs", "sim q_target starts seed dofs threads kind", defaults=("thesis",))
AdaptInputs.__doc__ = ("sim: the thesis room's SimInputs; q_target (S x 3 rad) at the simulation samples; "
                       "starts, seed, dofs, threads of the adaptation; kind: the arm's room.")


def gather(scene, inp, dofs=None):
    """Adaptation inputs from the simulation inputs ``inp`` (main thread)."""
    s = settings(scene).sim
    if inp.q_target is None:
        raise SynergistError(f"scene {scene.name}: no target Action to adapt the muscles to")
    q = np.column_stack([np.interp(inp.sim_frames, inp.frames, inp.q_target[:, j]) for j in range(3)])
    return AdaptInputs(inp, q, int(s.adapt_starts), int(s.adapt_seed), tuple(dofs or sim_desc.DOFS),
                       preferences.worker_threads())


def compute(inp, progress=None, max_iter=None):
    """Adapt per DoF (bpy-free; ``max_iter`` default 40); raises errors.Cancelled when
    ``progress`` is cancelled (checked between DoFs)."""
    from .....sim.thesis import adapt as sim_adapt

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


def store(scene, inp, res):
    """Keep the adapted model and its r^2 before/after in the scene (main thread)."""
    s = settings(scene).sim
    s.adapted_desc = json.dumps(res.desc)
    s.adapt_r2_before = [res.r2_before[d] for d in sim_desc.DOFS]
    s.adapt_r2_after = [res.r2_after[d] for d in sim_desc.DOFS]


def note(action, res):
    """Nothing to add to the re-simulated Action (the thesis arm's report is the panel's rows)."""
