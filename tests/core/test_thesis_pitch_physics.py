"""Issue 22 on the thesis arm: bounded strength, the physics block, one throw for every verb.

A real pitch (000870, right-handed) through ``motion-synergies`` (``--restarts 5``), then
``direct`` and ``simulate --synergies`` on what it wrote. Reads ../shared/data (never copied).
"""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from synergist.cli import main
from synergist.sim.myoarm.spec import MAX_STRENGTH_FACTOR
from synergist.sim.thesis import description
from synergist.workflows import motion_synergies as MS

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
PITCH = DATA / "real-throws" / "000870_003252_74_195_002_FF_808.c3d"
RATE_HZ = 200.0

pytestmark = pytest.mark.skipif(not PITCH.exists(), reason="shared data missing")


@pytest.fixture(scope="module")
def pitch_q():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # marker-gap notes
        return MS.thesis_motion(PITCH, RATE_HZ)


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """motion-synergies on the pitch: (output folder, stdout, report)."""
    import contextlib
    import io

    out = tmp_path_factory.mktemp("pitch870")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["motion-synergies", str(PITCH), "--restarts", "5", "--out", str(out)]) == 0
    return out, buf.getvalue(), json.loads((out / "report.json").read_text())


def test_strength_is_bounded_and_the_need_reported(pitch_q):
    q, _ = pitch_q
    pub = {m["name"]: m["F0_N"] for m in description.default_description()["muscles"]}
    desc, rep = MS.adapt_to_motion(description.default_description(), q, RATE_HZ, cutoff_hz=10.0)
    free, rep_free = MS.adapt_to_motion(description.default_description(), q, RATE_HZ, cutoff_hz=10.0,
                                        max_factor=1e9)
    assert rep["max_strength_factor"] == MAX_STRENGTH_FACTOR == 3.0
    for mu in desc["muscles"]:  # F0 = published x the DoF's factor, at most 3x
        d = rep["dofs"][mu["dof"]]
        assert d["published_F0_N"][mu["name"]] == pub[mu["name"]]
        assert mu["F0_N"] == pytest.approx(pub[mu["name"]] * d["strength_factor"], rel=1e-12)
        assert 1.0 <= d["strength_factor"] <= 3.0
    for dof, d in rep["dofs"].items():
        # the need is the unbounded factor (what the arm got before the bound: measured x9-30 here)
        assert d["strength_needed"] == pytest.approx(rep_free["dofs"][dof]["strength_factor"], rel=1e-9)
        assert d["strength_factor"] == pytest.approx(min(d["strength_needed"], 3.0))
    assert rep["dofs"]["shoulder"]["strength_needed"] > 10  # a 3D elevation on a sagittal hinge
    over = [dof for dof, d in rep["dofs"].items() if d["strength_needed"] > 3.0]
    assert over and len(rep["notes"]) == len(over)
    for dof, note in zip(over, rep["notes"]):
        need = rep["dofs"][dof]["strength_needed"]
        assert note == (f"the thesis arm cannot carry this motion: the {dof} muscles would need {need:.1f}x "
                        f"their F0 (capped at 3x)")
    assert max(m["F0_N"] for m in free["muscles"]) > 10 * max(m["F0_N"] for m in desc["muscles"]) / 3


def test_a_motion_within_the_bound_is_not_capped(synergy_motion):
    _, _, _, q, _ = synergy_motion  # tests/core/conftest.py's planted motion (a name clash with
    # tests/blender/conftest.py on sys.path rules out importing it)
    _, rep = MS.adapt_to_motion(description.default_description(), q, 100.0)
    assert rep["notes"] == []
    for d in rep["dofs"].values():
        assert d["strength_factor"] == d["strength_needed"] <= 3.0


def test_report_physics_block_and_cli_lines(made, pitch_q):
    out, text, rep = made
    _, info = pitch_q
    ph = rep["physics"]
    syn = json.loads((out / "synergies.json").read_text())
    assert syn["motion"]["physics"] == ph and syn["motion"]["notes"] == rep["notes"]
    assert ph["release_frame"] == info["release_frame"] and ph["hand_marker"] == "RFIN"
    sim, recd = ph["release_hand_speed_m_s"]["simulated"], ph["release_hand_speed_m_s"]["recorded"]
    ceiling = ph["kinematic_ceiling_m_s"]
    # measured: 4.57 m/s simulated, 26.3 recorded, 8.87 ceiling (3.34 with the targets' 10 Hz second low-pass)
    assert 20.0 < recd < 35.0
    assert 0.5 < sim < ceiling < 0.5 * recd  # three sagittal hinges cannot throw a pitch, and say so
    assert 0.0 < ph["kinematic_ceiling_second_lowpass_m_s"] < ceiling
    assert ph["note"].startswith("kinematic_ceiling_m_s:")
    assert ph["strength_factor"] == {d: 3.0 for d in ("shoulder", "elbow", "wrist")}
    assert ph["strength_needed"] == {d: v["strength_needed"] for d, v in rep["adapted"]["dofs"].items()}
    assert set(ph["r2_whole_clip"]) == {"shoulder", "elbow", "wrist"}
    assert ph["peak_internal_rotation_deg_s"] == {"simulated": None, "recorded": None}  # no such DoF
    lines = text.splitlines()
    assert f"release hand speed {sim:.2f} m/s simulated, {recd:.2f} m/s recorded (RFIN)" in lines
    assert sum(ln.startswith(f"kinematic ceiling {ceiling:.2f} m/s") for ln in lines) == 1
    notes = [ln for ln in lines if ln.startswith("note: the thesis arm cannot carry this motion")]
    assert notes == [f"note: {n}" for n in rep["notes"]] and len(notes) == 3


def test_direct_starts_from_the_throw_motion_synergies_made(made, tmp_path, capsys):
    out, _, rep = made
    capsys.readouterr()
    assert main(["direct", str(PITCH), "--synergies", str(out / "synergies.json"), "--release-speed", "+10%",
                 "--out", str(tmp_path / "d.json")]) == 0
    d = json.loads((tmp_path / "d.json").read_text())
    assert d["arm"] == str(out / "arm.json")
    assert d["release_frame"] == rep["physics"]["release_frame"]
    # before issue 22: 6.01 vs 7.50 m/s (direct clipped C, which reaches 1.2-1.5, to [0, 1])
    C = np.asarray(json.loads((out / "synergies.json").read_text())["trials"][0]["C"])
    assert C.max() > 1.0
    assert d["original"]["release_speed_m_s"] == pytest.approx(rep["physics"]["release_hand_speed_m_s"]["simulated"],
                                                               abs=0.01)


def test_simulate_uses_the_arm_motion_synergies_wrote(made, tmp_path, capsys):
    out, _, rep = made
    capsys.readouterr()
    assert main(["simulate", "--targets", str(PITCH), "--synergies", str(out / "synergies.json"),
                 "--out", str(tmp_path / "s.json")]) == 0
    text = capsys.readouterr().out
    notes = [ln for ln in text.splitlines() if ln.startswith("note: arm ")]
    assert len(notes) == 1 and str(out / "arm.json") in notes[0]
    res = json.loads((tmp_path / "s.json").read_text())
    assert res["arm"] == str(out / "arm.json")
    # the default arm gave r^2 0.10 / -0.09; the adapted one the throw of motion-synergies (measured 0.752 /
    # 0.801 against 0.754 / 0.809: simulate starts at rest, motion-synergies with the recorded rates)
    for dof in ("shoulder", "elbow"):
        assert res["r2"][dof] == pytest.approx(rep["r2_sim"][dof], abs=0.05)
