"""The ``angles`` verb on a real pitch: files, exit codes, one-line errors."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from synergist.cli import main

PITCH = (Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real-throws"
         / "000870_003252_74_195_002_FF_808.c3d")
COLUMNS = ["time_s"] + [f"{d}_deg" for d in (
    "shoulder_plane", "shoulder_elevation", "shoulder_rotation", "elbow_flexion", "forearm_pronation",
    "wrist_flexion", "wrist_deviation", "shoulder_abduction", "shoulder_horizontal_abduction",
    "shoulder_external_rotation")]


def test_angles_verb_writes_the_four_files(tmp_path, capsys):
    if not PITCH.is_file():
        pytest.fail(f"shared test data missing: {PITCH}")
    out = tmp_path / "a"
    assert main(["angles", str(PITCH), "--side", "auto", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "R arm (plug-in-gait markers" in printed and "release_s = 1.919 s" in printed
    with open(out / "angles.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == COLUMNS and len(rows) == 1 + 747
    elbow = np.array([float(r[COLUMNS.index("elbow_flexion_deg")]) for r in rows[1:]])
    meta = json.loads((out / "angles.json").read_text())
    assert meta["side"] == "R" and meta["rate_hz"] == 360.0 and meta["lowpass"]["cutoff_hz"] == 20.0
    assert meta["marker_map"]["R"]["EM"] == "RMELB" and meta["events"]["release_s"] == pytest.approx(1.9194, abs=1e-3)
    assert meta["max_deg"]["elbow_flexion_deg"] == pytest.approx(elbow.max(), abs=1e-3)
    assert set(meta["conventions"]) == set(COLUMNS[1:])
    assert (out / "angles.mot").read_text().startswith("angles\nversion=1\nnRows=747\nnColumns=11\ninDegrees=yes\nendheader\n")
    assert (out / "angles.png").read_bytes()[:4] == b"\x89PNG"


def test_angles_verb_errors_are_one_line(tmp_path, capsys):
    assert main(["angles", str(PITCH), "--markers", str(tmp_path / "none.json"), "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "cannot read the marker map" in err
    assert main(["angles", str(tmp_path / "x.csv"), "--out", str(tmp_path)]) == 1
    assert "reads a .c3d file" in capsys.readouterr().err
    assert main(["angles", str(PITCH), "--side", "X"]) == 2


def test_warnings_are_one_line_naming_the_file(tmp_path):
    """A Python warning on the command line is one line, ``synergist VERB: warning: FILE: ...``:
    no source line, no install path (run in a child process, as a user would)."""
    import subprocess
    import sys

    c3d = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real" / "markers_analogs.c3d"
    p = subprocess.run([sys.executable, "-m", "synergist", "angles", str(c3d), "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert lines and all(ln.startswith(f"synergist angles: warning: {c3d}: ") for ln in lines), lines
    assert not any("warnings.warn" in ln or "site-packages" in ln or ".py:" in ln for ln in lines), lines
