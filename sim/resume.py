"""Resumable rollouts: re-simulate a clip only from where its controls changed (bpy-free, both arms).

A live edit of one key changes the excitations only inside that key's support; before it the
throw is the previous rollout's. :func:`rollout` runs ``mujoco.rollout`` in chunks of
``every`` samples and keeps, at each chunk's first sample, the full-physics state and the
constraint solver's warm start (``qacc_warmstart``: ``mjSTATE_FULLPHYSICS`` leaves it out, and
a rollout restarted without it drifts by about 1e-3 rad over a throw). :func:`resume` compares
the new per-step controls with the previous run's, restarts at the last checkpoint at or before
the first changed step and splices the states. A chunked rollout that carries the warm start is
the unchunked one bit for bit, so a resumed run equals a full re-simulation exactly
(``tests/test_resume.py``).
"""

from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import SynergistError
from .rollout import rollout_pool

EVERY = 5  # samples between checkpoints: at most this many samples re-simulated before an edit


@dataclass
class Run:
    """One rollout of a clip of T samples with its checkpoints."""

    n_sub: int             # physics steps per sample
    every: int             # samples between checkpoints
    state0: np.ndarray     # (nstate,) the full-physics state the clip starts from
    ctrl: np.ndarray       # ((T-1) n_sub x nu) the per-step controls rolled out
    states: np.ndarray     # (T x nstate) the state at each sample (state0 first)
    warm: np.ndarray       # (n_checkpoints x nv) qacc_warmstart at samples 0, every, 2 every, ...
    restart: int = 0       # the sample this run restarted at
    resumed: bool = False  # False: a full rollout
    model: object = None   # the MjModel rolled out (a run resumes only on the same one)

    @property
    def changed_from(self):
        """The first sample whose state may differ from the run this one resumed (0 for a full
        rollout, T when nothing changed)."""
        return self.restart + 1 if self.resumed else 0


def _check(model, state0, ctrl, n_sub):
    state0 = np.ascontiguousarray(state0, dtype=float).ravel()
    ctrl = np.ascontiguousarray(ctrl, dtype=float)
    nstate = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    if state0.size != nstate:
        raise SynergistError(f"rollout: the initial state has {state0.size} values, the model {nstate}")
    if ctrl.ndim != 2 or ctrl.shape[1] != model.nu or ctrl.shape[0] % n_sub or ctrl.shape[0] == 0:
        raise SynergistError(f"rollout: controls of shape {ctrl.shape} are not ((T-1) x {n_sub}) x {model.nu}")
    return state0, ctrl


def _chunks(model, data, run, first):
    """Roll ``run`` out from checkpoint ``first`` to the end, in place."""
    T = run.states.shape[0]
    pool = rollout_pool(0)
    n_sub = run.n_sub
    for c in range(first, run.warm.shape[0]):
        k0 = c * run.every
        k1 = min(k0 + run.every, T - 1)
        nstep = (k1 - k0) * n_sub
        out = np.empty((1, nstep, run.states.shape[1]))
        pool.rollout([model], [data], run.states[k0][None], run.ctrl[None, k0 * n_sub:k1 * n_sub], nstep=nstep,
                     state=out, skip_checks=True, initial_warmstart=run.warm[c][None])
        run.states[k0 + 1:k1 + 1] = out[0, n_sub - 1::n_sub]
        if c + 1 < run.warm.shape[0]:
            run.warm[c + 1] = data.qacc_warmstart
    return run


def rollout(model, data, state0, ctrl, n_sub, every=EVERY):
    """A full rollout of ``ctrl`` ((T-1) n_sub x nu, per physics step) from ``state0`` (nstate,
    full physics) on ``data`` (an MjData of ``model``), kept as a :class:`Run`."""
    state0, ctrl = _check(model, state0, ctrl, n_sub)
    every = int(every)
    if every < 1:
        raise SynergistError(f"rollout: checkpoints every {every} samples: must be at least 1")
    T = ctrl.shape[0] // n_sub + 1
    states = np.empty((T, state0.size))
    states[0] = state0
    warm = np.zeros((-(-(T - 1) // every), model.nv))  # the first chunk starts cold, as mujoco.rollout
    return _chunks(model, data, Run(n_sub, every, state0, ctrl, states, warm, model=model), 0)


def resume(model, data, prev, state0, ctrl, n_sub):
    """The rollout of ``ctrl`` from ``state0``, re-using ``prev`` (a :class:`Run` or None) up to
    its last checkpoint before the first step whose control differs; equal to
    :func:`rollout` (bit for bit). Another model (even a recompiled one), start, clip length
    or step count rolls out in full."""
    state0, ctrl = _check(model, state0, ctrl, n_sub)
    if (prev is None or prev.model is not model or prev.n_sub != n_sub or prev.ctrl.shape != ctrl.shape
            or not np.array_equal(prev.state0, state0)):
        return rollout(model, data, state0, ctrl, n_sub, prev.every if prev is not None else EVERY)
    diff = np.flatnonzero(np.any(ctrl != prev.ctrl, axis=1))
    T = prev.states.shape[0]
    if diff.size == 0:
        return Run(n_sub, prev.every, state0, ctrl, prev.states.copy(), prev.warm.copy(), T - 1, True, model)
    c = int(diff[0]) // n_sub // prev.every
    run = Run(n_sub, prev.every, state0, ctrl, prev.states.copy(), prev.warm.copy(), c * prev.every, True, model)
    return _chunks(model, data, run, c)
