"""``simulate --model myoarm`` on the shared upper-limb trial (13 EMG channels, markers)."""

import json
from pathlib import Path

from synergist.cli import main

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "real" / "markers_analogs.c3d"


def test_simulate_myoarm_on_the_real_trial(tmp_path, capsys):
    out = tmp_path / "r.json"
    rc = main(["simulate", "--model", "myoarm", "--targets", str(DATA), "--emg", str(DATA), "--out", str(out)])
    assert rc == 0
    rep = json.loads(out.read_text())
    assert set(rep["r2"]) == {"elv_angle", "shoulder_elv", "shoulder_rot", "elbow_flexion", "pro_sup", "flexion",
                              "deviation"}
    assert rep["model"]["model"] == "myoarm" and rep["model"]["options"]["girdle"] == "coupled"  # cli/myoarm.py DEFAULT_BUILD
    mm = rep["muscle_map"]
    assert {r["channel"] for r in mm["not_mapped"]} == {"TrapU", "TrapL", "Gd_dent"}
    driven = {r["muscle"]: r["driven_by"] for r in mm["muscles"]}
    assert driven["DELT1"] == "channel DeltA" and driven["LAT2"] == "channel Lasti"
    text = capsys.readouterr().out
    assert "r2 shoulder_elv" in text and "not mapped" in text


def test_myoarm_needs_a_c3d_target(capsys):
    assert main(["simulate", "--model", "myoarm", "--emg", str(DATA)]) != 0
    assert "give the markers' C3D with --targets FILE.c3d" in capsys.readouterr().err
    assert main(["simulate", "--model", "opensim"]) != 0
    assert "invalid choice: 'opensim'" in capsys.readouterr().err
