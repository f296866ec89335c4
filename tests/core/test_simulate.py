"""Simulation semantics (zero-order hold, sampling, batching), r^2, and the demo targets."""

import math

import mujoco
import numpy as np
import pytest

from synergist.demo import data as demo_data
from synergist.errors import SynergistError
from synergist.demo import targets as demo_targets
from synergist.sim.thesis import description as D
from synergist.sim.thesis import model as Mo
from synergist.sim.thesis import simulate as S


# fixture `arm` (the default arm): conftest.py


@pytest.fixture(scope="module")
def planted():
    W, trials = demo_data.make_trials(seed=0)
    return W, trials


def test_activations_from_synergies():
    rng = np.random.default_rng(0)
    W, C = rng.uniform(0, 1, (6, 2)), rng.uniform(0, 1, (2, 50))
    a = S.activations_from_synergies(W, C)
    assert a.shape == (50, 6)
    np.testing.assert_allclose(a, np.clip((W @ C).T, 0, 1))
    assert a.max() == 1.0 and (W @ C).max() > 1  # clipped
    Wt = np.repeat(W[None], 50, axis=0)  # time-varying but constant = time-invariant
    np.testing.assert_allclose(S.activations_from_synergies(Wt, C), a)
    Wt[10:] *= 0.5
    assert not np.allclose(S.activations_from_synergies(Wt, C)[10:], a[10:])
    with pytest.raises(SynergistError, match="W"):
        S.activations_from_synergies(W[:5], C)


def test_simulate_matches_a_plain_mj_step_loop(arm):
    rng = np.random.default_rng(1)
    T = 30
    ctrl = rng.uniform(0, 0.6, (T, 6))
    q0 = np.array([0.8, 1.1, -0.2])
    res = S.simulate(arm, ctrl, rate_hz=100.0, q0=q0)
    # reference: hold ctrl[k] for the 10 steps of [t_k, t_k+1), record q at t_k
    data = mujoco.MjData(arm)
    data.qpos[:] = q0
    data.act[:] = ctrl[0]
    q_ref = [data.qpos.copy()]
    for k in range(T - 1):
        data.ctrl[:] = ctrl[k]
        for _ in range(10):
            mujoco.mj_step(arm, data)
        q_ref.append(data.qpos.copy())
    np.testing.assert_allclose(res.q, np.array(q_ref), rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.t, np.arange(T) / 100.0)
    assert res.seconds > 0
    # a 50 Hz run holds each sample over 20 steps
    res50 = S.simulate(arm, ctrl[:5], rate_hz=50.0, q0=q0)
    data = mujoco.MjData(arm)
    data.qpos[:] = q0
    data.act[:] = ctrl[0]
    for k in range(4):
        data.ctrl[:] = ctrl[k]
        for _ in range(20):
            mujoco.mj_step(arm, data)
    np.testing.assert_allclose(res50.q[-1], data.qpos, atol=1e-12)


def test_default_start_is_the_keyframe(arm):
    res = S.simulate(arm, np.zeros((3, 6)))
    np.testing.assert_allclose(res.q[0], [D.Q0_RAD[n] for n in D.DOFS])


def test_batch_equals_single_runs(arm):
    rng = np.random.default_rng(2)
    batch = rng.uniform(0, 0.7, (5, 40, 6))
    q0 = rng.uniform(0.2, 1.2, (5, 3))
    qb = S.simulate_batch(arm, batch, q0=q0, threads=2)
    assert qb.shape == (5, 40, 3)
    for i in range(5):
        np.testing.assert_allclose(qb[i], S.simulate(arm, batch[i], q0=q0[i]).q, rtol=0, atol=1e-12)
    assert not np.allclose(qb[0], qb[1])


def test_batch_with_model_variants(arm):
    desc = D.default_description()
    strong = Mo.set_parameters(Mo.build_model(desc), desc)
    strong.actuator_gainprm[0, 2] *= 2  # a stronger m1 (shoulder flexor)
    ctrl = np.full((2, 60, 6), 0.3)
    q = S.simulate_batch(arm, ctrl, threads=2, models=[arm, strong])
    assert q[1, -1, 0] > q[0, -1, 0] + 0.05  # more shoulder flexion
    np.testing.assert_allclose(q[0], S.simulate(arm, ctrl[0]).q, atol=1e-12)


def test_r2():
    rng = np.random.default_rng(3)
    target = rng.normal(size=(100, 3))
    assert S.r2(target, target) == {"shoulder": 1.0, "elbow": 1.0, "wrist": 1.0}
    r = S.r2(np.tile(target.mean(0), (100, 1)), target)
    assert all(abs(v) < 1e-12 for v in r.values())
    noisy = target + 0.1 * rng.normal(size=target.shape)
    r = S.r2(noisy, target)
    for i, name in enumerate(D.DOFS):
        ss_tot = np.sum((target[:, i] - target[:, i].mean()) ** 2)
        assert r[name] == pytest.approx(1 - np.sum((noisy[:, i] - target[:, i]) ** 2) / ss_tot)
    # a constant target DoF: 1.0 when matched exactly, else 0.0 (analysis/metrics.py)
    const = np.ones((100, 3))
    assert S.r2(target, const) == {"shoulder": 0.0, "elbow": 0.0, "wrist": 0.0}
    assert S.r2(const, const) == {"shoulder": 1.0, "elbow": 1.0, "wrist": 1.0}
    with pytest.raises(SynergistError, match="T x 3"):
        S.r2(target[:, :2], target[:, :2])


def test_bad_inputs_raise(arm):
    with pytest.raises(SynergistError, match="NaN"):
        S.simulate(arm, np.full((10, 6), np.nan))
    with pytest.raises(SynergistError, match="T x 6"):
        S.simulate(arm, np.zeros((10, 5)))
    with pytest.raises(SynergistError, match="outside"):
        S.simulate(arm, np.full((10, 6), 1.5))
    with pytest.raises(SynergistError, match="whole fraction"):
        S.simulate(arm, np.zeros((10, 6)), rate_hz=300.0)
    with pytest.raises(SynergistError, match="threads"):
        S.simulate_batch(arm, np.zeros((2, 10, 6)), threads=0)


def test_equilibrium_holds_still(arm, planted):
    W, trials = planted
    a0 = S.activations_from_synergies(W, trials[0]["C"])[0]
    q0 = S.equilibrium(arm, a0)
    res = S.simulate(arm, np.tile(a0, (100, 1)), q0=q0)
    assert np.max(np.abs(res.q - q0)) < 1e-6  # 1 s at rest


def test_planted_synergies_reproduce_the_demo_targets(arm, planted):
    W, trials = planted
    lo = np.array([D.DOF_RANGES_RAD[n][0] for n in D.DOFS])
    hi = np.array([D.DOF_RANGES_RAD[n][1] for n in D.DOFS])
    excursions = []
    for trial in trials:
        q_target = demo_targets.target_angles(W, trial["C"], rate_hz=100.0)
        assert q_target.shape == (trial["C"].shape[1], 3)
        res = S.simulate(arm, S.activations_from_synergies(W, trial["C"]), q0=q_target[0])
        r = S.r2(res.q, q_target)
        assert min(r.values()) > 0.999, (trial["name"], r)
        assert np.all(q_target >= lo) and np.all(q_target <= hi), trial["name"]  # within joint ranges
        excursions.append(np.ptp(q_target, axis=0))
    # a throw, not a twitch: every DoF moves by more than 15 deg in every trial
    assert np.min(excursions) > math.radians(15)
    # energy rises with distance: the 7 m throws flex the shoulder further than the 2 m ones
    ex = np.array(excursions)
    assert ex[-6:, 0].mean() > ex[:6, 0].mean()
