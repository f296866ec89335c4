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

from collections import namedtuple
from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import SynergistError
from .rollout import rollout_pool

Steps = namedtuple("Steps", "ctrl state0 n_sub model")
Steps.__doc__ = ("What an arm rolls out for B excitation sequences (``Arm.controls``): per-physics-step controls "
                 "(B x (T-1) n_sub x nu), initial full-physics states (B x nstate), physics steps per sample, "
                 "the compiled model.")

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
    valid: int = -1        # the last sample whose state is this run's (-1: all, T - 1); a run stopped
    #                        at ``until`` holds the run it resumed's states after it (stale)

    def __post_init__(self):
        if self.valid < 0:
            self.valid = self.states.shape[0] - 1

    @property
    def changed_from(self):
        """The first sample whose state may differ from the run this one resumed (0 for a full
        rollout, T when nothing changed)."""
        return self.restart + 1 if self.resumed else 0

    @property
    def complete(self):
        """Whether every sample's state is this run's (not stopped early at ``until``)."""
        return self.valid == self.states.shape[0] - 1


def _check(model, state0, ctrl, n_sub):
    state0 = np.ascontiguousarray(state0, dtype=float).ravel()
    ctrl = np.ascontiguousarray(ctrl, dtype=float)
    nstate = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    if state0.size != nstate:
        raise SynergistError(f"rollout: the initial state has {state0.size} values, the model {nstate}")
    if ctrl.ndim != 2 or ctrl.shape[1] != model.nu or ctrl.shape[0] % n_sub or ctrl.shape[0] == 0:
        raise SynergistError(f"rollout: controls of shape {ctrl.shape} are not ((T-1) x {n_sub}) x {model.nu}")
    return state0, ctrl


def _chunks(model, data, run, first, until=None):
    """Roll ``run`` out from checkpoint ``first`` to the end (or to the first chunk end at or
    after sample ``until``), in place; sets ``run.valid``."""
    T = run.states.shape[0]
    pool = rollout_pool(0)
    n_sub = run.n_sub
    run.valid = first * run.every
    for c in range(first, run.warm.shape[0]):
        if until is not None and run.valid >= until:
            break
        k0 = c * run.every
        k1 = min(k0 + run.every, T - 1)
        nstep = (k1 - k0) * n_sub
        out = np.empty((1, nstep, run.states.shape[1]))
        pool.rollout([model], [data], run.states[k0][None], run.ctrl[None, k0 * n_sub:k1 * n_sub], nstep=nstep,
                     state=out, skip_checks=True, initial_warmstart=run.warm[c][None])
        run.states[k0 + 1:k1 + 1] = out[0, n_sub - 1::n_sub]
        if c + 1 < run.warm.shape[0]:
            run.warm[c + 1] = data.qacc_warmstart
        run.valid = k1
    return run


def rollout(model, data, state0, ctrl, n_sub, every=EVERY, until=None):
    """A full rollout of ``ctrl`` ((T-1) n_sub x nu, per physics step) from ``state0`` (nstate,
    full physics) on ``data`` (an MjData of ``model``), kept as a :class:`Run` (``until``: as in
    :func:`resume`; the samples after it hold NaN)."""
    state0, ctrl = _check(model, state0, ctrl, n_sub)
    every = int(every)
    if every < 1:
        raise SynergistError(f"rollout: checkpoints every {every} samples: must be at least 1")
    T = ctrl.shape[0] // n_sub + 1
    states = np.full((T, state0.size), np.nan)
    states[0] = state0
    warm = np.zeros((-(-(T - 1) // every), model.nv))  # the first chunk starts cold, as mujoco.rollout
    return _chunks(model, data, Run(n_sub, every, state0, ctrl, states, warm, model=model), 0, until)


def resume(model, data, prev, state0, ctrl, n_sub, until=None):
    """The rollout of ``ctrl`` from ``state0``, re-using ``prev`` (a :class:`Run` or None) up to
    its last checkpoint before the first step whose control differs (and within the samples
    ``prev`` holds as its own: ``prev.valid``); equal to :func:`rollout` (bit for bit). Another
    model (even a recompiled one), start, clip length or step count rolls out in full.
    ``until`` (a sample, or None: the end): when resuming, stop at the first checkpoint at or
    after it (a live update's shown frame first); ``run.valid`` says how far the states are this
    run's, the rest are ``prev``'s, and a later call with ``prev=run`` goes on from there. A full
    rollout (nothing to resume) ignores it: there are no earlier states to show after it."""
    state0, ctrl = _check(model, state0, ctrl, n_sub)
    if (prev is None or prev.model is not model or prev.n_sub != n_sub or prev.ctrl.shape != ctrl.shape
            or not np.array_equal(prev.state0, state0)):
        return rollout(model, data, state0, ctrl, n_sub, prev.every if prev is not None else EVERY)
    diff = np.flatnonzero(np.any(ctrl != prev.ctrl, axis=1))
    T = prev.states.shape[0]
    if diff.size == 0 and prev.complete:
        return Run(n_sub, prev.every, state0, ctrl, prev.states.copy(), prev.warm.copy(), T - 1, True, model)
    first = min(int(diff[0]) // n_sub if diff.size else T - 1, prev.valid)  # the last sample still prev's
    c = first // prev.every
    run = Run(n_sub, prev.every, state0, ctrl, prev.states.copy(), prev.warm.copy(), c * prev.every, True, model)
    return _chunks(model, data, run, c, until)


_DATAS = []  # [(model, [MjData])]: per-thread data of the models batched lately


def _datas(model, n):
    for m, ds in _DATAS:
        if m is model:
            break
    else:
        ds = []
        _DATAS.append((model, ds))
        del _DATAS[:-8]
    while len(ds) < max(n, 1):
        ds.append(mujoco.MjData(model))
    return ds[:max(n, 1)]


def _usable(ref, model, state0, S, nu, n_sub):
    return (ref is not None and ref.complete and ref.model is model and ref.n_sub == n_sub and ref.ctrl.shape[0] >= S
            and ref.ctrl.shape[1] == nu and np.all(state0 == ref.state0[None]))


def first_changes(ref, model, state0, ctrl, n_sub):
    """(B,) the first physics step at which each of B control sequences (B x steps x nu) from
    ``state0`` (B x nstate) leaves ``ref``'s (steps: none), or None where ``ref`` cannot be
    resumed for them (another model, start or step count)."""
    state0 = np.atleast_2d(state0)
    ctrl = ctrl if np.ndim(ctrl) == 3 else np.asarray(ctrl)[None]
    S = ctrl.shape[1]
    if not _usable(ref, model, state0, S, ctrl.shape[2], n_sub):
        return None
    moved = np.any(ctrl != ref.ctrl[None, :S], axis=2)
    return np.where(moved.any(axis=1), moved.argmax(axis=1), S)


def closest(refs, model, state0, ctrl, n_sub):
    """The run of ``refs`` that B control sequences share the most steps with (None: none)."""
    best, most = None, 0
    for r in refs:
        f = first_changes(r, model, state0, ctrl, n_sub)
        if f is not None and int(f.sum()) > most:
            best, most = r, int(f.sum())
    return best


def batch(model, ref, state0, ctrl, n_sub, threads=2, groups=4):
    """States (B x T x nstate) at the samples of B rollouts of ``ctrl`` (B x (T-1) n_sub x nu,
    per physics step) from ``state0`` (B x nstate), and the samples rolled out (all B together:
    B (T - 1) for full rollouts).
    Where ``ref`` (a :class:`Run` of ``model``, at least as long) starts where they all do and
    shares their first controls, each restarts at ref's last checkpoint before its own first
    changed step, with ref's warm start there, and takes ref's states before (a solver's
    difference columns for keys near the release re-simulate only from there): the B are
    sorted by that sample and rolled out in up to ``groups`` batches, each from its earliest
    checkpoint. Else they roll out in full, cold started as :func:`rollout`. Either way the
    states equal full rollouts bit for bit."""
    state0 = np.ascontiguousarray(state0, dtype=float)
    ctrl = np.ascontiguousarray(ctrl, dtype=float)
    B, S = ctrl.shape[:2]
    T = S // n_sub + 1
    states = np.empty((B, T, state0.shape[1]))
    first = first_changes(ref, model, state0, ctrl, n_sub)
    if first is None:
        states[:, 0] = state0
        states[:, 1:] = _batched(model, state0, ctrl, None, n_sub, T - 1, threads)
        return states, B * (T - 1)
    ck = np.minimum(first // n_sub // ref.every, ref.warm.shape[0] - 1)  # each one's checkpoint
    order = np.argsort(ck, kind="stable")
    done = 0
    for g in np.array_split(order, min(max(1, int(groups)), B)):
        if g.size == 0:
            continue
        c = int(ck[g].min())
        k0 = c * ref.every
        if int(first[g].min()) >= S:  # unchanged: ref's throw
            states[g] = ref.states[None, :T]
            continue
        done += g.size * (T - 1 - k0)
        states[g, :k0 + 1] = ref.states[None, :k0 + 1]
        states[g, k0 + 1:] = _batched(model, np.repeat(ref.states[k0][None], g.size, axis=0), ctrl[g][:, k0 * n_sub:],
                                      np.repeat(ref.warm[c][None], g.size, axis=0), n_sub, T - 1 - k0, threads)
    return states, done


def _batched(model, state0, ctrl, warm, n_sub, n_samples, threads):
    """(B x n_samples x nstate) states at the ends of the samples of one batched rollout."""
    B = state0.shape[0]
    nthread = threads if B > 1 else 0
    nstep = n_samples * n_sub
    out = np.empty((B, nstep, state0.shape[1]))
    rollout_pool(nthread).rollout([model] * B, _datas(model, nthread), np.ascontiguousarray(state0),
                                  np.ascontiguousarray(ctrl), nstep=nstep, state=out, skip_checks=True,
                                  initial_warmstart=warm,
                                  chunk_size=max(1, B // (2 * max(nthread, 1))) if B > 1 else None)
    return out[:, n_sub - 1::n_sub]
