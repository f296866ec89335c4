"""Direct the throw: c_i keys re-optimised for release goals (sim/direct.py)."""

import numpy as np
import pytest

from synergist.errors import Cancelled, SynergistError
from synergist.sim import ballistics, direct
from synergist.sim.thesis import description, model, simulate
from synergist.sim.thesis.arm import ThesisArm

RATE_HZ = 100.0
W_PLANTED = np.array([[0.90, 0.15], [0.10, 0.55], [0.15, 0.85], [0.80, 0.15], [0.70, 0.10], [0.10, 0.75]])


@pytest.fixture(scope="module")
def throw():
    """The thesis arm and a planted synergy-driven motion (W 6 x 2, C 2 x 120)."""
    W = W_PLANTED / np.linalg.norm(W_PLANTED, axis=0)
    t = np.arange(120) / RATE_HZ
    c1 = 0.9 * np.exp(-0.5 * ((t - 0.7) / 0.12) ** 2)
    c2 = 0.04 + 0.6 * np.exp(-0.5 * ((t - 0.4) / 0.09) ** 2) + 0.45 * np.exp(-0.5 * ((t - 0.95) / 0.08) ** 2)
    C = np.stack([c1, c2])
    arm = model.build_model(description.default_description())
    q0 = simulate.equilibrium(arm, simulate.activations_from_synergies(W, C)[0])
    return direct.Throw(ThesisArm(arm), RATE_HZ, q0=q0), W, C


def test_hand_kinematics_follow_the_segments(throw):
    arm, W, C = throw
    states = arm.run(np.clip((W @ C).T, 0, 1)[None])[0]
    pos, vel = arm.hand(states)
    q = arm.angles(states)
    L = [s["length_m"] for s in description.default_description()["segments"]]
    a1, a2, a3 = q[:, 0], q[:, 0] + q[:, 1], q[:, 0] + q[:, 1] + q[:, 2]
    x = L[0] * np.sin(a1) + L[1] * np.sin(a2) + L[2] * np.sin(a3)
    assert np.allclose(pos[:, 0], x, atol=1e-9)
    fd = np.gradient(pos, 1.0 / RATE_HZ, axis=0)
    assert np.max(np.abs(fd[5:-5] - vel[5:-5])) < 0.05 * np.abs(vel).max()


def test_release_speed_plus_ten_percent(throw):
    arm, W, C = throw
    res = direct.direct(arm, W, C, direct.Goals(release_speed_factor=1.10))
    speed0 = res.original["release_speed_m_s"]
    assert res.goal["release_speed_m_s"] == pytest.approx(1.10 * speed0)
    assert abs(res.errors["release_speed_relative"]) < 0.02
    assert res.achieved["release_speed_m_s"] > 1.08 * speed0
    assert min(res.r2_joints.values()) > 0.9  # the motion stays close to the original
    assert res.C.shape == C.shape and res.C.min() >= 0.0 and res.C.max() <= 1.0
    # the report's numbers are those of a plain forward simulation of the new curves
    sim = arm.run(np.clip((res.W @ res.C).T, 0, 1)[None])[0]
    pos, vel = arm.hand(sim[res.release_frame])
    assert np.linalg.norm(vel) == pytest.approx(res.achieved["release_speed_m_s"], rel=1e-9)


def test_hits_a_target_point(throw):
    arm, W, C = throw
    first = direct.original_release(arm, W, C)
    target = np.array(first["landing_m"]) + np.array([0.3, 0.0, 0.0])
    res = direct.direct(arm, W, C, direct.Goals(target_m=tuple(target)))
    assert res.errors["landing_m"] < 0.1
    fl = ballistics.flight(res.achieved["release_position_m"], res.achieved["release_velocity_m_s"], target[2])
    assert np.linalg.norm(fl.landing_m - target) < 0.1


def test_goals_are_checked_and_cancel_stops(throw):
    arm, W, C = throw
    with pytest.raises(SynergistError, match="no goal given"):
        direct.direct(arm, W, C, direct.Goals())
    with pytest.raises(SynergistError, match="not both"):
        direct.direct(arm, W, C, direct.Goals(release_speed_m_s=3.0, release_speed_factor=1.1))
    with pytest.raises(SynergistError, match="target_m"):
        direct.direct(arm, W, C, direct.Goals(target_m=(1.0, 2.0)))
    with pytest.raises(SynergistError, match="release frame 500"):
        direct.direct(arm, W, C, direct.Goals(release_speed_factor=1.1, release_frame=500))
    with pytest.raises(Cancelled):
        direct.direct(arm, W, C, direct.Goals(release_speed_factor=1.1), cancel=lambda: True)


def test_ball_path_for_baking_ends_where_the_report_lands(throw):
    arm, W, C = throw
    first = direct.original_release(arm, W, C)
    target = np.array(first["landing_m"]) + np.array([0.2, 0.0, 0.0])
    res = direct.direct(arm, W, C, direct.Goals(target_m=tuple(target)))
    t, path, rel, land = direct.ball_path(arm, res)
    assert np.allclose(path[rel], res.achieved["release_position_m"], atol=1e-9)  # in the hand until release
    assert np.allclose(land, res.achieved["landing_m"], atol=1e-9) and np.allclose(path[-1], land)
    assert np.all(np.diff(t) > 0) and t[rel] == pytest.approx(rel / RATE_HZ)
    v = (path[rel + 1] - path[rel]) / (t[rel + 1] - t[rel])  # free flight: starts at the release velocity
    assert np.allclose(v, np.array(res.achieved["release_velocity_m_s"]) + [0, 0, -0.5 * 9.81 * (t[rel + 1] - t[rel])],
                       atol=1e-9)
    _, dragged, _, land_d = direct.ball_path(arm, res, drag=ballistics.Drag())
    assert np.linalg.norm(land_d[:2] - path[rel][:2]) <= np.linalg.norm(land[:2] - path[rel][:2]) + 1e-9


def test_starts_from_the_given_c_even_above_one(throw):
    """Issue 22: motion-synergies' refined c_i exceed 1 (a = W c is what saturates); direct's
    original throw is the one those C drive, not a copy clipped to [0, 1], and its key bounds
    contain them."""
    arm, W, C = throw
    C = 1.6 * C  # c_1 peaks at 1.44
    assert C.max() > 1.2
    rel = 80
    res = direct.direct(arm, W, C, direct.Goals(release_speed_factor=1.05, release_frame=rel))
    given = direct.original_release(arm, W, C, release_frame=rel)["release_speed_m_s"]
    clipped = direct.original_release(arm, W, np.clip(C, 0.0, 1.0), release_frame=rel)["release_speed_m_s"]
    assert abs(given - clipped) > 0.01 * given  # the clip would change the throw
    assert res.original["release_speed_m_s"] == pytest.approx(given, rel=1e-9)
    assert abs(res.errors["release_speed_relative"]) < 0.02
    assert res.C.max() > 1.0 and res.C.max() <= C.max() + 1e-9  # curves in [0, max(1, C_i.max())]
