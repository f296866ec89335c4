"""Issue 13 on MyoArm, the slow acceptance test (about 100 s on the 2-core machine: three ~30 s runs; it reads
../shared/data, never copied): synergies from each shared pitch's markers alone (no EMG), N by the
model-order rule, and a forward simulation driven by W and C alone that reproduces the pitch with
r^2 >= 0.9 on shoulder elevation and elbow flexion, every DoF reported: with ``protocol="thesis"``
(elv_angle, shoulder_rot, pro_sup and deviation prescribed from the recording: everything kinematic
but shoulder elevation, elbow and wrist flexion), riding on the recorded trunk; through the verb's
own function, ``motion_files_myoarm``. The CLI test runs the default (issue 22): every arm DoF
muscle-driven, pitch ranges, bounded strength, the ``physics`` block, and one throw for every verb."""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from synergist import defaults
from synergist.sim.myoarm.arm import MyoArm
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
        rep = MS.motion_files_myoarm(DATA / name, tmp_path, restarts=10, seed=0, rate_hz=200.0, cutoff_hz=10.0,
                                     protocol="thesis")
    assert rep["rule"] == "vaf" and 2 <= rep["n_synergies"] <= 8  # N from the rule, far below the 32 muscles
    assert set(rep["r2_sim"]) == set(Sp.DOFS)  # every DoF reported
    assert rep["prescribed"] == list(defaults.MYOARM_THESIS_PROTOCOL) and rep["protocol"] == "thesis"
    assert all(1.0 <= f <= 3.0 for f in rep["strength"]["factors"].values()), rep["strength"]
    assert rep["r2_sim"]["shoulder_elv"] >= 0.9 and rep["r2_sim"]["elbow_flexion"] >= 0.9, rep["r2_sim"]
    # the synergy-space feedback pass alone does not get there: the keyframe refinement did
    assert rep["refinement"]["score"] < rep["refinement"]["score_tracking"]
    # physiological inverse dynamics (before the scaffold bodies' inertia was fixed: 500+ N m rms)
    assert rep["static_optimisation_residual_Nm"]["shoulder_elv"]["rms_id_Nm"] < 60.0
    syn = json.loads((tmp_path / "synergies.json").read_text())
    W, C = np.asarray(syn["W"]), np.asarray(syn["trials"][0]["C"])
    assert W.shape == (len(syn["muscles"]), rep["n_synergies"]) and W.min() >= 0 and 0 <= C.min() and C.max() <= 1
    # the reported r^2 is that of a plain forward simulation of a = W C: replay it from the files
    arm, _ = MyoArm.for_synergies(syn, tmp_path / "synergies.json")  # the build written beside them
    assert dict(arm.options["strength"]) == rep["strength"]["factors"] or not rep["strength"]["factors"]
    q, base, _ = MS.myoarm_motion(DATA / name, arm.model, 200.0, 10.0)
    assert list(syn["muscles"]) == list(MSim.info(arm.model).muscle_names)
    target = inverse.derivatives(q, 200.0, 10.0)[0]  # the low-passed recording the r^2 is taken against
    sim = MS.myoarm_forward(arm.model, target[0], 200.0, base)(W, C)
    r2 = MSim.r2(sim, target)
    for dof in ("shoulder_elv", "elbow_flexion"):
        assert r2[dof] == pytest.approx(rep["r2_sim"][dof], abs=1e-6)


def test_cli_motion_synergies_then_direct_on_myoarm(tmp_path, capsys):
    """The verbs end to end on pitch 000870 with their defaults: ``motion-synergies --model myoarm``
    (every arm DoF muscle-driven, the physics block), ``simulate`` of its synergies (the same
    throw: the build written beside them), then ``direct --model myoarm --release-speed +10%``
    from the same throw (its original release speed equals motion-synergies' to 0.01 m/s;
    achieved within 2 %)."""
    from synergist.cli import main

    src = str(DATA / PITCHES[0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["motion-synergies", src, "--model", "myoarm", "--restarts", "5", "--out", str(tmp_path)]) == 0
        out = capsys.readouterr().out
        assert "r2 shoulder_rot" in out and "prescribed" not in out and "release hand speed" in out
        assert "strength (F0 x, bounded to 3): shoulder 3" in out and "note: the shoulder muscles would need" in out
        rep = json.loads((tmp_path / "report.json").read_text())
        assert rep["prescribed"] == [] and rep["muscle_driven"] == list(Sp.DOFS)
        phys = rep["physics"]
        assert phys["muscle_driven_dofs"] == list(Sp.DOFS)
        for key in ("release_hand_speed_m_s", "peak_elbow_extension_deg_s", "peak_internal_rotation_deg_s"):
            assert set(phys[key]) == {"simulated", "recorded"} and phys[key]["recorded"] > 0, (key, phys[key])
        assert 20.0 < phys["release_hand_speed_m_s"]["recorded"] < 30.0  # the hand marker, filtered once
        assert set(phys["r2_throwing_phase"]) == set(Sp.DOFS) and set(phys["residual_share"]) == set(Sp.DOFS)
        assert phys["strength_factor"] and all(1.0 <= f <= 3.0 for f in phys["strength_factor"].values())
        # why it falls short: full-activation capacity against the demand, by part of the throw (rms of the
        # parts recombine into the phase's), and where the all-muscle feedback pass lost the track
        cap = phys["capacity"]
        assert set(cap["capacity_shortfall_n_m"]) == set(Sp.DOFS) and "capacity: at full activation" in out
        a, b = phys["throwing_phase_s"]
        n = {p: 0 for p in ("before_release", "release", "after_release")}
        for k in range(int(round(a * 200.0)), int(round(b * 200.0)) + 1):
            d = k - phys["release_frame"]
            n["before_release" if d < -5 else "after_release" if d > 5 else "release"] += 1
        for dof, parts in cap["capacity_shortfall_n_m"].items():
            whole = sum(n[p] * parts[p] ** 2 for p in n) / sum(n.values())
            assert parts["throwing_phase"] ** 2 == pytest.approx(whole, rel=1e-9, abs=1e-9), (dof, parts)
        assert set(cap["feedback_tracking_lost_s"]) == set(Sp.DOFS)
        assert all(t is None or -0.5 <= t <= 0.0 for t in cap["feedback_tracking_lost_s"].values())
        # and where the published muscle paths stop pulling as they do inside the published ranges: at the
        # recorded layback (-131 deg shoulder_rot) the external rotators' arms have turned internal
        paths = phys["muscle_paths"]
        assert "INFSP" in [r["muscle"] for r in paths["moment_arm_reversals"]["shoulder_rot"]], paths
        assert "INFSP" not in paths["at_extreme"]["shoulder_rot"]["muscles_pulling_outward"]
        assert paths["at_extreme"]["shoulder_rot"]["angle_deg"] < -90.0
        assert paths["never_active"] == ["LAT1"] and "muscle paths: beyond the published ranges: shoulder_rot" in out
        # the muscles' own torque in the simulated throw, beside the inverse dynamics' demand: of its order
        # (the simulated throw is chaotic: below 1x where this was written, 1.03x on an AMD EPYC with AVX2)
        ir = phys["peak_internal_rotation_torque_n_m"]
        assert 0.3 * ir["inverse_dynamics"] < ir["simulated"] < 1.5 * ir["inverse_dynamics"], ir
        assert phys["second_lowpass_hz"] is None and phys["frames_outside_published_range"]["shoulder_rot"] > 0
        # issue 22's goal (r^2 >= 0.9 on the four DoF that make the throw, release speed >= 0.9x the hand
        # marker's) is not reached; measured 0.92 / 0.65 / 0.79 / 0.79 and 15.7 of 26.3 m/s (kinematic
        # ceiling 23.3): these bounds keep it from falling back to the three-weight refinement's 0.42 / 0.23
        # on plane and rotation or the 12 m/s throw
        big4 = ("elv_angle", "shoulder_elv", "shoulder_rot", "elbow_flexion")
        assert min(rep["r2_sim"][d] for d in big4) >= 0.6, rep["r2_sim"]
        speed = phys["release_hand_speed_m_s"]
        assert 0.5 * speed["recorded"] <= speed["simulated"] <= phys["kinematic_ceiling_m_s"] + 1.0, (speed, phys)
        # its synergies drive ``simulate --model myoarm`` on the build written beside them: the same throw
        sim = tmp_path / "sim.json"
        capsys.readouterr()
        assert main(["simulate", "--model", "myoarm", "--targets", src, "--synergies", str(tmp_path / "synergies.json"),
                     "--out", str(sim)]) == 0
        srep = json.loads(sim.read_text())
        assert srep["kinematic_dofs"] == []
        assert srep["muscle_map"]["driven"] == srep["muscle_map"]["total"] and not srep["muscle_map"]["not_mapped"]
        assert srep["drive"] == f"synergies {tmp_path / 'synergies.json'}"  # its own C, resampled to the targets
        for d in big4:
            assert abs(srep["r2"][d] - rep["r2_sim"][d]) < 0.02, (d, srep["r2"], rep["r2_sim"])
        assert main(["direct", src, "--model", "myoarm", "--synergies", str(tmp_path / "synergies.json"),
                     "--release-speed", "+10%", "--out", str(tmp_path / "r.json")]) == 0
    r = json.loads((tmp_path / "r.json").read_text())
    assert r["model"] == "myoarm" and r["release_frame"] == rep["recording"]["release_frame"]
    assert r["original"]["release_speed_m_s"] == pytest.approx(phys["release_hand_speed_m_s"]["simulated"], abs=0.01)
    assert r["goal"]["release_speed_m_s"] == pytest.approx(1.1 * r["original"]["release_speed_m_s"])
    assert abs(r["errors"]["release_speed_relative"]) < 0.02
