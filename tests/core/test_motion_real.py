"""Issue 13 on real data: synergies from a real pitch's markers alone (no EMG) on the thesis
arm, the throw directed from them, and W from motion against W from EMG on the shared
upper-limb trial. Reads ../shared/data (never copied)."""

import warnings
from pathlib import Path

import numpy as np
import pytest

from synergist.analysis import emg, pipeline
from synergist.workflows import motion_synergies as MS
from synergist.sim.thesis import description, model
from synergist.sim.thesis.arm import ThesisArm
from synergist.sim import direct, inverse

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
PITCH = DATA / "real-throws" / "001002_003132_72_216_001_FF_924.c3d"
UPPER = DATA / "real" / "markers_analogs.c3d"
RATE_HZ = 200.0
CUTOFF_HZ = 10.0


@pytest.fixture(scope="module")
def pitch():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # marker-gap notes
        q, info = MS.thesis_motion(PITCH, RATE_HZ)
    desc, report = MS.adapt_to_motion(description.default_description(), q, RATE_HZ, cutoff_hz=CUTOFF_HZ)
    arm = model.build_model(desc)
    res = MS.from_motion(arm, q, RATE_HZ, restarts=20, seed=0, cutoff_hz=CUTOFF_HZ)
    return arm, q, info, res, report


def test_pitch_synergies_from_markers_reproduce_shoulder_and_elbow(pitch):
    _, q, info, res, report = pitch
    assert res.rule == "slope" and 2 <= res.n < 6  # N chosen by the rule, below the 6 muscles
    # bounded strength (F0 x 3 at most, issue 22): measured 0.770 / 0.808; it was >= 0.9 (0.94 / 0.89 at
    # restarts 5) when adapt_to_motion scaled F0 without bound (x35 shoulder, x9 elbow, x24 wrist)
    assert res.r2_sim["shoulder"] >= 0.75 and res.r2_sim["elbow"] >= 0.78, res.r2_sim
    assert set(res.r2_sim) == {"shoulder", "elbow", "wrist"}  # every DoF reported (the wrist is not reproduced)
    for dof, r in res.residual.items():
        # the capped arm leaves part of the inverse-dynamics torque to the residual (measured rms 18.4 of
        # 30.3 N m shoulder, 3.6 of 16.7 elbow, 1.1 of 2.2 wrist); unbounded it was below 1 %
        assert 0.1 * r["rms_id_Nm"] < r["rms_Nm"] < 0.7 * r["rms_id_Nm"], (dof, r)
    for dof in ("shoulder", "elbow", "wrist"):  # a pitch needs a far stronger arm than the thesis's: capped
        assert report["dofs"][dof]["strength_factor"] == 3.0 and report["dofs"][dof]["strength_needed"] > 3.0
    assert info["release_frame"] == pytest.approx(1.450 * RATE_HZ, abs=2)


def test_directing_the_pitch(pitch):
    arm, _, info, res, _ = pitch
    inv = inverse.inverse_dynamics(arm, res.q_target, RATE_HZ)
    throw = direct.Throw(ThesisArm(arm), RATE_HZ, q0=res.q_target[0], qd0=inv.qd[0])
    faster = direct.direct(throw, res.W, res.C, direct.Goals(release_speed_factor=1.10,
                                                             release_frame=info["release_frame"]))
    assert abs(faster.errors["release_speed_relative"]) < 0.02, faster.errors
    orig = faster.original
    ahead = np.array(orig["release_velocity_m_s"]) * [1.0, 1.0, 0.0]
    target = np.array(orig["landing_m"]) + ahead / np.linalg.norm(ahead)
    hit = direct.direct(throw, res.W, res.C, direct.Goals(target_m=tuple(target), release_frame=info["release_frame"]))
    # bounded strength (F0 x 3 at most, issue 22): 1 m farther is out of the capped arm's reach (measured:
    # 0.58 m short, converged with 13 of 24 free keys at their bounds; 0.57 m with 150 iterations); the
    # unbounded arm (F0 x35 on the shoulder) reached it within 0.1 m
    assert not hit.reached and 0.3 < hit.errors["landing_m"] < 0.65, hit.errors
    gain = np.dot(np.subtract(hit.achieved["landing_m"], orig["landing_m"]), ahead / np.linalg.norm(ahead))
    assert gain > 0.35, gain  # yet it throws farther, toward the target (measured 0.42 m)
    assert hit.limits["keys_at_bounds"] > 0
    assert min(hit.r2_joints.values()) > 0.9  # the throw stays close to the recorded one up to release


def test_w_from_motion_against_w_from_emg():
    trials, _ = pipeline.load_trials([str(UPPER)], channels=["Delt_ant.EMG1", "Delt_post.EMG3", "Biceps.EMG4",
                                                             "Triceps.EMG5"])
    ex = pipeline.extract(trials, emg.Settings(), n="auto", restarts=20, seed=0)
    assert ex.muscles == ["DeltA", "DeltP", "Bic", "TrpLg"]  # = m1..m4 of the thesis arm
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        q, _ = MS.thesis_motion(UPPER, 100.0)
    desc, _ = MS.adapt_to_motion(description.default_description(), q, 100.0, cutoff_hz=6.0)
    res = MS.from_motion(model.build_model(desc), q, 100.0, n=ex.n, restarts=20, seed=0, cutoff_hz=6.0, refine=False)
    matches = MS.match_synergies(res.W[:4], ex.W)
    cosines = sorted(c for _, _, c in matches)
    # measured: 0.99 and 0.93 for two of the three synergies, 0.33 for the third
    assert cosines[-1] > 0.95 and cosines[-2] > 0.85, matches
