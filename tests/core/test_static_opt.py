"""Static optimisation, activation dynamics, computed muscle control and synergies from motion."""

import numpy as np
import pytest

from synergist.workflows import motion_synergies as MS
from synergist.analysis import pipeline
from synergist.errors import SynergistError
from synergist.sim import cmc, inverse, static_opt
from synergist.sim.thesis import simulate

RATE_HZ = 100.0  # the rate of conftest.synergy_motion


@pytest.fixture(scope="module")
def motion(synergy_motion):
    arm, W, C, q, act = synergy_motion
    inv = inverse.inverse_dynamics(arm, q, RATE_HZ)
    return arm, W, C, q, act, inv


def test_static_optimisation_meets_the_torques_with_no_more_effort_than_the_truth(motion):
    arm, W, _, _, act, inv = motion
    so = static_opt.static_optimisation(arm, inv)
    assert so.a.shape == act.shape and so.a.min() >= 0.0 and so.a.max() <= 1.0
    summary = so.residual_summary()
    for name in ("shoulder", "elbow", "wrist"):
        assert summary[name]["rms_Nm"] < 1e-3 * summary[name]["rms_id_Nm"], summary
    # the true activations meet the same torques (to the ID error), so the least-squares
    # optimum spends at most their effort, and far less: no co-contraction
    assert np.sum(so.a ** 2) < 0.8 * np.sum(act ** 2)
    # synergy-space static optimisation with the planted W: a = W c within the bounds
    so_w = static_opt.static_optimisation(arm, inv, W=W)
    assert so_w.c.shape == (act.shape[0], 2) and so_w.c.min() >= 0.0
    with pytest.raises(SynergistError, match="non-negative 6 x N"):
        static_opt.static_optimisation(arm, inv, W=-np.ones((6, 2)))
    with pytest.raises(SynergistError, match="no actuator 'm9'"):
        static_opt.static_optimisation(arm, inv, muscles=["m1", "m9"])


def test_activation_dynamics_match_mujoco_and_invert(motion):
    arm, _, _, _, _, _ = motion
    rng = np.random.default_rng(3)
    u = np.clip(np.cumsum(0.2 * rng.standard_normal((60, 6)), axis=0) * 0.3 + 0.4, 0.0, 1.0)
    res = simulate.simulate(arm, u, RATE_HZ)
    ids, _ = static_opt.muscle_actuators(arm)
    prm = static_opt.activation_params(arm, ids)
    act = u[0].copy()
    mine = [act]
    for k in range(59):
        act, _ = static_opt.step_activation(u[k], act, prm, arm.opt.timestep, 10)
        mine.append(act)
    assert np.max(np.abs(np.array(mine) - res.act)) < 1e-9  # the same Euler steps as MuJoCo
    # excitations that reach given activations at the samples
    target = res.act
    u_back = static_opt.excitations_from_activations(arm, target, RATE_HZ)
    again = simulate.simulate(arm, u_back, RATE_HZ)
    assert np.max(np.abs(again.act[1:] - target[1:])) < 1e-6


def test_computed_muscle_control_tracks_and_replays_exactly(motion):
    arm, _, _, q, _, inv = motion
    track = cmc.computed_muscle_control(arm, q, RATE_HZ)
    assert min(track.r2.values()) > 0.98, track.r2
    replay = simulate.simulate(arm, track.u, RATE_HZ, q0=track.q[0], qd0=track.qd[0])
    assert np.max(np.abs(replay.q - track.q)) < 1e-9
    with pytest.raises(SynergistError, match="omega_hz"):
        cmc.computed_muscle_control(arm, q, RATE_HZ, omega_hz=0.0)


def test_synergies_from_motion_recover_the_planted_ones_and_reproduce_the_motion(motion):
    arm, W, _, q, _, inv = motion
    res = MS.from_motion(arm, q, RATE_HZ, restarts=5, seed=0,
                         forward=lambda Wm, Cm: simulate.simulate(
                             arm, simulate.activations_from_synergies(Wm, Cm), RATE_HZ, q0=inv.q[0], qd0=inv.qd[0]).q)
    assert res.n == 2 and res.rule == "slope"
    matches = MS.match_synergies(res.W, W)
    assert min(c for _, _, c in matches) > 0.95, matches  # from motion alone, no EMG
    assert res.r2_sim["shoulder"] > 0.99 and res.r2_sim["elbow"] > 0.99 and res.r2_sim["wrist"] > 0.98, res.r2_sim
    out = res.to_json()
    reference = pipeline.Extraction(muscles=[], n=1, W=np.zeros((1, 1)), trials=[], r2=[], vaf=[], r2_muscle=[],
                                    vaf_muscle=[], rule="", settings={}, seed=0, restarts=1, seconds=0.0).to_json()
    assert set(reference) <= set(out)  # the extract format, plus the motion report
    assert np.asarray(out["trials"][0]["C"]).shape == (2, q.shape[0]) and out["muscles"] == res.muscles
    with pytest.raises(SynergistError, match="number of synergies must be 1..6"):
        MS.from_motion(arm, q, RATE_HZ, n=7)
