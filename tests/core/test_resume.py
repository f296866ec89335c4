"""Resumed rollouts (sim/resume.py) equal a full re-simulation, on both arms (issue 20)."""

import numpy as np
import pytest

from synergist.errors import SynergistError
from synergist.sim import resume
from synergist.sim.myoarm import simulate as MS
from synergist.sim.myoarm import spec as Sp
from synergist.sim.thesis import simulate as TS

RATE = 100.0
T = 160


def _pulse(T, m, seed):
    """Smooth excitations (T x m) in [0, 1]: two bumps per muscle at seeded times."""
    rng = np.random.default_rng(seed)
    t = np.arange(T)[:, None]
    c = rng.uniform(0, T, (2, m))
    amp = rng.uniform(0.1, 0.6, (2, m))
    return np.clip((amp[:, None] * np.exp(-0.5 * ((t[None] - c[:, None]) / 12.0) ** 2)).sum(0), 0.0, 1.0)


def _edit(u, k0, k1, scale=1.6):
    v = u.copy()
    v[k0:k1] = np.clip(v[k0:k1] * scale + 0.05, 0.0, 1.0)
    return v


@pytest.fixture(scope="module")
def myo():
    model = Sp.build(Sp.Options(girdle="locked", hand_muscles="none", timestep_s=0.005))[0]
    return model, len(MS.info(model).muscles)


def _myo_full(model, u, q0=None):
    return MS.run(model, u[None], RATE, q0=q0, threads=0, full_state=True)[0][0]


def test_myoarm_resumed_after_an_edit_equals_a_full_rollout(myo):
    model, m = myo
    u = _pulse(T, m, 0)
    first = MS.run_resumable(model, u, RATE)
    assert not first.resumed and first.changed_from == 0
    assert np.abs(first.states - _myo_full(model, u)).max() <= 1e-12  # chunks + warm starts = one rollout
    for k0 in (57, 100):  # an edit inside a chunk and one on a checkpoint
        v = _edit(u, k0, k0 + 12)
        r = MS.run_resumable(model, v, RATE, previous=first)
        assert r.resumed and r.restart == k0 // resume.EVERY * resume.EVERY and r.changed_from == r.restart + 1
        full = _myo_full(model, v)
        assert np.abs(r.states - full).max() <= 1e-9
        assert np.array_equal(r.states[:r.changed_from], first.states[:r.changed_from])
        assert np.abs(full - first.states).max() > 1e-4  # the edit moved the arm: the comparison means something
    same = MS.run_resumable(model, u, RATE, previous=first)
    assert same.changed_from == T and np.array_equal(same.states, first.states)


def test_myoarm_another_start_rolls_out_in_full(myo):
    model, m = myo
    u = _pulse(T, m, 1)
    first = MS.run_resumable(model, u, RATE)
    q0 = np.array([0.3, 0.6, 0.2, 1.0, 0.3, 0.0, 0.0])
    r = MS.run_resumable(model, u, RATE, q0=q0, previous=first)
    assert not r.resumed and np.abs(r.states - _myo_full(model, u, q0)).max() <= 1e-12
    short = MS.run_resumable(model, u[:100], RATE, previous=first)  # another clip length
    assert not short.resumed and short.states.shape[0] == 100
    other = Sp.build(Sp.Options(girdle="locked", hand_muscles="none", timestep_s=0.005, vmax="source"))[0]
    r = MS.run_resumable(other, u, RATE, previous=first)  # same sizes, other muscles: never spliced
    assert not r.resumed and np.abs(r.states - _myo_full(other, u)).max() <= 1e-12


def test_thesis_resumed_after_an_edit_equals_a_full_rollout(arm):
    u = _pulse(T, 6, 2)
    first = TS.states_resumable(arm, u, RATE)
    assert np.abs(first.states - TS.states(arm, u, RATE)).max() <= 1e-12
    for k0 in (33, 120):
        v = _edit(u, k0, k0 + 20)
        r = TS.states_resumable(arm, v, RATE, previous=first)
        assert r.resumed and r.restart == k0 // resume.EVERY * resume.EVERY
        full = TS.states(arm, v, RATE)
        assert np.abs(r.states - full).max() <= 1e-9
        assert np.abs(full - first.states).max() > 1e-4


def test_bad_controls_are_one_line_errors(myo):
    model, _ = myo
    with pytest.raises(SynergistError, match="controls of shape"):
        resume.rollout(model, MS.info(model).data(1)[0], MS.initial_state(model)[0], np.zeros((7, model.nu)), 2)
    with pytest.raises(SynergistError, match="initial state has 3 values"):
        resume.rollout(model, MS.info(model).data(1)[0], np.zeros(3), np.zeros((8, model.nu)), 2)


def test_myoarm_run_stopped_at_a_sample_then_continued_equals_a_full_rollout(myo):
    """A live update's shown frame first: ``until`` stops the rollout at the first checkpoint at
    or after that sample (``valid``); the states so far are the full rollout's, and a later call
    from the stopped run (the same controls, or another edit before or after where it stopped)
    goes on from its own states only and equals a full rollout."""
    model, m = myo
    u = _pulse(T, m, 3)
    first = MS.run_resumable(model, u, RATE)
    v = _edit(u, 57, 69)
    full_v = _myo_full(model, v)
    part = MS.run_resumable(model, v, RATE, previous=first, until=82)
    assert part.resumed and not part.complete and part.valid == 85 and part.restart == 55
    assert np.abs(part.states[:part.valid + 1] - full_v[:part.valid + 1]).max() <= 1e-9
    assert np.array_equal(part.states[part.valid + 1:], first.states[part.valid + 1:])  # the rest is stale
    done = MS.run_resumable(model, v, RATE, previous=part)  # nothing edited since: goes on at 85
    assert done.complete and done.restart == 85 and np.abs(done.states - full_v).max() <= 1e-9
    for k0 in (30, 120):  # another edit before and after where the stopped run ended
        w = _edit(v, k0, k0 + 10, 0.7)
        r = MS.run_resumable(model, w, RATE, previous=part)
        assert r.complete and r.restart == min(k0, part.valid) // resume.EVERY * resume.EVERY
        assert np.abs(r.states - _myo_full(model, w)).max() <= 1e-9
    assert MS.run_resumable(model, u, RATE, until=12).complete  # nothing to resume: a full rollout
    data = MS.info(model).data(1)[0]
    ctrl = MS.controls(model, u[None], rate_hz=RATE)[0]
    cold = resume.rollout(model, data, first.state0, ctrl, first.n_sub, until=12)  # the rest is not known
    assert cold.valid == 15 and np.isnan(cold.states[16:]).all()
    assert np.abs(cold.states[:16] - first.states[:16]).max() <= 1e-12
    done = resume.resume(model, data, cold, first.state0, ctrl, first.n_sub)
    assert done.complete and done.restart == 15 and np.abs(done.states - first.states).max() <= 1e-12
    # a stopped run is never the reference of batched columns (its later states are stale)
    assert resume.first_changes(part, model, part.state0[None], part.ctrl[None], part.n_sub) is None
    assert resume.first_changes(done, model, done.state0[None], done.ctrl[None], done.n_sub) is not None
