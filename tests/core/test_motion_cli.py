"""The ``motion-synergies`` and ``direct`` verbs on a planted motion written as an angles.csv."""

import json

import numpy as np
import pytest

from synergist.cli import main
from synergist.sim.thesis import description, model, simulate

RATE_HZ = 100.0
W_PLANTED = np.array([[0.90, 0.15], [0.10, 0.55], [0.15, 0.85], [0.80, 0.15], [0.70, 0.10], [0.10, 0.75]])


@pytest.fixture(scope="module")
def angles_csv(tmp_path_factory):
    """A planted synergy-driven motion (thesis arm, 1.2 s at 100 Hz) as an angles.csv in degrees."""
    W = W_PLANTED / np.linalg.norm(W_PLANTED, axis=0)
    t = np.arange(120) / RATE_HZ
    c1 = 0.9 * np.exp(-0.5 * ((t - 0.7) / 0.12) ** 2)
    c2 = 0.04 + 0.6 * np.exp(-0.5 * ((t - 0.4) / 0.09) ** 2) + 0.45 * np.exp(-0.5 * ((t - 0.95) / 0.08) ** 2)
    arm = model.build_model(description.default_description())
    a = simulate.activations_from_synergies(W, np.stack([c1, c2]))
    q = simulate.simulate(arm, a, RATE_HZ, q0=simulate.equilibrium(arm, a[0])).q
    assert q[:, 0].min() > 0  # the shoulder hinge reads as a positive elevation
    path = tmp_path_factory.mktemp("motion") / "angles.csv"
    lines = ["time_s,shoulder_elevation_deg,elbow_flexion_deg,wrist_flexion_deg"]
    lines += [f"{tk:.4f},{a:.6f},{b:.6f},{c:.6f}" for tk, (a, b, c) in zip(t, np.degrees(q))]
    path.write_text("\n".join(lines) + "\n")
    return path, q


def test_motion_synergies_then_direct(angles_csv, tmp_path, capsys):
    path, q = angles_csv
    out = tmp_path / "syn"
    rc = main(["motion-synergies", str(path), "--no-adapt", "--rate", "100", "--cutoff", "0", "--restarts", "5",
               "--out", str(out)])
    assert rc == 0
    syn = json.loads((out / "synergies.json").read_text())
    assert syn["n_synergies"] == 2 and syn["muscles"] == list(description.MUSCLES)
    assert np.asarray(syn["trials"][0]["C"]).shape == (2, q.shape[0])
    report = json.loads((out / "report.json").read_text())
    assert report["r2_sim"]["shoulder"] > 0.95 and report["r2_sim"]["elbow"] > 0.95
    assert (out / "activations.csv").read_text().startswith("time_s,m1,m2,m3,m4,m5,m6")
    capsys.readouterr()
    rc = main(["direct", str(path), "--synergies", str(out / "synergies.json"), "--release-speed", "+10%",
               "--release-frame", "80", "--out", str(tmp_path / "r.json"), "--synergies-out", str(tmp_path / "s2.json")])
    assert rc == 0
    rep = json.loads((tmp_path / "r.json").read_text())
    for key in ("release_speed_m_s", "release_height_m", "release_direction", "landing_m"):
        assert key in rep["achieved"]
    assert rep["goal"]["release_speed_m_s"] == pytest.approx(1.1 * rep["original"]["release_speed_m_s"])
    assert abs(rep["errors"]["release_speed_relative"]) < 0.02
    assert "goal release_speed_m_s" in capsys.readouterr().out
    new = json.loads((tmp_path / "s2.json").read_text())
    assert new["trials"][0]["C"] == rep["C"]


def test_direct_needs_a_goal_and_a_readable_synergies_file(angles_csv, tmp_path, capsys):
    path, _ = angles_csv
    assert main(["direct", str(path), "--synergies", str(tmp_path / "none.json"), "--out", str(tmp_path / "r.json")]) != 0
    assert "give a goal" in capsys.readouterr().err
    assert main(["direct", str(path), "--synergies", str(tmp_path / "none.json"), "--release-speed", "fast",
                 "--out", str(tmp_path / "r.json")]) != 0
    assert "cannot read the synergies" in capsys.readouterr().err
    syn = tmp_path / "s.json"
    syn.write_text(json.dumps({"muscles": list(description.MUSCLES), "W": np.eye(6)[:, :2].tolist(),
                               "trials": [{"name": "t", "rate": 100.0, "C": np.zeros((2, 50)).tolist()}]}))
    assert main(["direct", str(path), "--synergies", str(syn), "--release-speed", "fast",
                 "--out", str(tmp_path / "r.json")]) != 0
    assert "--release-speed 'fast'" in capsys.readouterr().err
    assert main(["motion-synergies", str(tmp_path / "x.bvh"), "--out", str(tmp_path)]) != 0
    assert "C3D with markers or an angles.csv" in capsys.readouterr().err


@pytest.fixture(scope="module")
def motion_synergies(angles_csv, tmp_path_factory):
    path, _ = angles_csv
    out = tmp_path_factory.mktemp("syn_goals")
    assert main(["motion-synergies", str(path), "--no-adapt", "--rate", "100", "--cutoff", "0", "--restarts", "5",
                 "--out", str(out)]) == 0
    return path, out / "synergies.json"


def test_direct_with_an_unreachable_goal_exits_4_and_says_not_reached(motion_synergies, tmp_path, capsys):
    """A goal inside the physical ranges that this arm cannot reach (55 m/s from a throw of a few
    m/s): the report is written with reached = false, what held it back, and the exit code is 4."""
    path, syn = motion_synergies
    out = tmp_path / "r.json"
    capsys.readouterr()
    rc = main(["direct", str(path), "--synergies", str(syn), "--release-speed", "55", "--release-frame", "80",
               "--out", str(out)])
    err = capsys.readouterr().err
    rep = json.loads(out.read_text())
    assert rc == 4 and rep["reached"] is False and "release_speed_m_s" in rep["unmet"]
    assert rep["achieved"]["release_speed_m_s"] < 0.5 * 55
    assert "goal not reached" in err and "converged" not in err and err.count("\n") == 1
    assert {"keys_at_bounds", "keys", "saturated_muscles", "muscles"} <= set(rep["limits"])
    assert rep["limits"]["keys_at_bounds"] + rep["limits"]["saturated_muscles"] > 0  # bounds or muscles: the reason


@pytest.mark.parametrize("goal,msg", [
    (["--release-speed", "1e9"], r"release speed 1e\+09 m/s is outside 0-60 m/s"),
    (["--release-speed", "+1000%"], r"release speed change \+1000% is outside"),
    (["--target", "1e9", "0", "0"], r"is more than 200 m away"),
    (["--release-height", "-5"], r"release height -5 m is outside -1..4 m"),
])
def test_direct_refuses_goals_outside_physical_ranges(motion_synergies, tmp_path, capsys, goal, msg):
    path, syn = motion_synergies
    capsys.readouterr()
    rc = main(["direct", str(path), "--synergies", str(syn), *goal, "--out", str(tmp_path / "r.json")])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1
    import re

    assert re.search(msg, err), err
    assert not (tmp_path / "r.json").exists()
