"""Issue 13 on MyoArm, the slow acceptance test (about 100 s on the 2-core machine: three ~30 s runs; it reads
../shared/data, never copied): synergies from each shared pitch's markers alone (no EMG), N by the
model-order rule, and a forward simulation driven by W and C alone that reproduces the pitch with
r^2 >= 0.9 on shoulder elevation and elbow flexion, every DoF reported. MyoArm's fast build with
elv_angle, shoulder_rot, pro_sup and deviation prescribed from the recording (the thesis's
protocol: everything kinematic but shoulder elevation, elbow and wrist flexion), riding on the
recorded trunk; through the verb's own function, ``motion_files_myoarm``."""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from synergist.workflows import motion_synergies as MS
from synergist.sim import inverse
from synergist.sim.myoarm import simulate as MSim
from synergist.sim.myoarm import spec as Sp

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "real-throws"
PITCHES = ["000870_003252_74_195_002_FF_808.c3d", "001002_003132_72_216_001_FF_924.c3d"]


@pytest.mark.parametrize("name", PITCHES)
def test_pitch_synergies_from_markers_reproduce_shoulder_elevation_and_elbow(name, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # marker-gap notes
        rep = MS.motion_files_myoarm(DATA / name, tmp_path, restarts=10, seed=0, rate_hz=200.0, cutoff_hz=10.0)
    assert rep["rule"] == "vaf" and 2 <= rep["n_synergies"] <= 8  # N from the rule, far below the 32 muscles
    assert set(rep["r2_sim"]) == set(Sp.DOFS)  # every DoF reported
    assert rep["prescribed"] == list(MS.MYOARM_PRESCRIBED)
    assert rep["r2_sim"]["shoulder_elv"] >= 0.9 and rep["r2_sim"]["elbow_flexion"] >= 0.9, rep["r2_sim"]
    # the synergy-space feedback pass alone does not get there: the keyframe refinement did
    assert rep["refinement"]["score"] < rep["refinement"]["score_tracking"]
    # physiological inverse dynamics (before the scaffold bodies' inertia was fixed: 500+ N m rms)
    assert rep["static_optimisation_residual_Nm"]["shoulder_elv"]["rms_id_Nm"] < 60.0
    syn = json.loads((tmp_path / "synergies.json").read_text())
    W, C = np.asarray(syn["W"]), np.asarray(syn["trials"][0]["C"])
    assert W.shape == (len(syn["muscles"]), rep["n_synergies"]) and W.min() >= 0 and 0 <= C.min() and C.max() <= 1
    # the reported r^2 is that of a plain forward simulation of a = W C: replay it from the files
    arm = MS.myoarm_model()
    q, base, _ = MS.myoarm_motion(DATA / name, arm.model, 200.0, 10.0)
    assert list(syn["muscles"]) == list(MSim.info(arm.model).muscle_names)
    target = inverse.derivatives(q, 200.0, 10.0)[0]  # the low-passed recording the r^2 is taken against
    sim = MS.myoarm_forward(arm.model, target[0], 200.0, base)(W, C)
    r2 = MSim.r2(sim, target)
    for dof in ("shoulder_elv", "elbow_flexion"):
        assert r2[dof] == pytest.approx(rep["r2_sim"][dof], abs=1e-6)


def test_cli_motion_synergies_then_direct_on_myoarm(tmp_path, capsys):
    """The verbs end to end on pitch 000870: ``motion-synergies --model myoarm``, then ``direct
    --model myoarm --release-speed +10%`` (achieved within 2 %)."""
    from synergist.cli import main

    src = str(DATA / PITCHES[0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["motion-synergies", src, "--model", "myoarm", "--restarts", "5", "--out", str(tmp_path)]) == 0
        out = capsys.readouterr().out
        assert "r2 shoulder_elv" in out and "(prescribed: follows the recording, not a result)" in out
        rep = json.loads((tmp_path / "report.json").read_text())
        assert min(rep["r2_sim"]["shoulder_elv"], rep["r2_sim"]["elbow_flexion"]) >= 0.9, rep["r2_sim"]
        # its synergies (rows named after MyoArm's muscles, C at 200 Hz) drive ``simulate --model myoarm``
        # on the same build: every muscle driven, the same reproduction
        sim = tmp_path / "sim.json"
        capsys.readouterr()
        assert main(["simulate", "--model", "myoarm", "--targets", src, "--synergies", str(tmp_path / "synergies.json"),
                     "--out", str(sim)]) == 0  # no --myoarm: the build the synergies were made with
        assert "note: --myoarm girdle=locked,hand_muscles=none,timestep_s=0.005" in capsys.readouterr().out
        srep = json.loads(sim.read_text())
        assert srep["kinematic_dofs"] == ["elv_angle", "shoulder_rot", "pro_sup", "deviation"]
        assert srep["muscle_map"]["driven"] == srep["muscle_map"]["total"] and not srep["muscle_map"]["not_mapped"]
        assert srep["drive"] == f"synergies {tmp_path / 'synergies.json'}"  # its own C, resampled to the targets
        for d in ("shoulder_elv", "elbow_flexion"):
            assert srep["r2"][d] >= 0.9 and abs(srep["r2"][d] - rep["r2_sim"][d]) < 0.02, (d, srep["r2"], rep["r2_sim"])
        assert main(["direct", src, "--model", "myoarm", "--synergies", str(tmp_path / "synergies.json"),
                     "--release-speed", "+10%", "--out", str(tmp_path / "r.json")]) == 0
    r = json.loads((tmp_path / "r.json").read_text())
    assert r["model"] == "myoarm" and r["release_frame"] == rep["recording"]["release_frame"]
    assert r["goal"]["release_speed_m_s"] == pytest.approx(1.1 * r["original"]["release_speed_m_s"])
    assert abs(r["errors"]["release_speed_relative"]) < 0.02
