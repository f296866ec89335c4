"""Envelope control points written hundreds of times in one process do not crash Blender.

Writing a point's ``min`` / ``max`` by attribute runs an RNA update that reads past the 16-byte
point (a native crash, the rare ``make test`` segfault of earlier runs); the bridge writes them
with ``foreach_set``. The stress runs in a child process with the faulthandler on, so a crash
fails this test with its trace instead of killing the run."""

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _stress(rounds, mode):
    return subprocess.run([sys.executable, "-X", "faulthandler", str(HERE / "envelope_stress.py"), str(rounds), mode],
                          capture_output=True, text=True, timeout=300)


def test_bridge_writes_envelope_points_hundreds_of_times_without_a_crash():
    for run in range(3):
        p = _stress(2000, "bridge")
        assert p.returncode == 0 and "ok 2000" in p.stdout, (
            f"run {run}: exit {p.returncode}\n{p.stdout[-2000:]}\n{p.stderr[-4000:]}")
