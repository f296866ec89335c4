"""The built linux-x64 zip installs through Blender's own extension installer into a throwaway
user profile, enables, and disables/re-enables cleanly (real Blender, the bpy module)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def linux_zip():
    zips = sorted((ROOT / "dist").glob("synergist-*-linux_x64.zip"))
    assert zips, "dist/ has no linux_x64 zip: `make test` builds it first (make build)"
    return max(zips, key=lambda p: p.stat().st_mtime)


def test_zip_contents(linux_zip):
    import zipfile

    names = zipfile.ZipFile(linux_zip).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert not any(n.startswith(("tests/", "bench/", ".venv/", "tools/", "out/")) for n in names)
    wheels = [n for n in names if n.startswith("wheels/")]
    assert any("scipy" in w and "manylinux" in w for w in wheels)
    assert any("mujoco_core" in w and "manylinux" in w for w in wheels)
    assert not any("numpy" in w for w in wheels), "numpy must not be bundled"
    assert not any("win_amd64" in w or "macosx" in w for w in wheels)
    for name in ("matplotlib", "contourpy", "kiwisolver", "pillow"):  # the figures (issue 10 item 7)
        assert sum(w.startswith(f"wheels/{name}-") and "linux" in w for w in wheels) == 2, name
    for name in ("cycler", "fonttools", "packaging", "pyparsing", "python_dateutil", "tzdata", "threadpoolctl"):
        assert any(w.startswith(f"wheels/{name}-") for w in wheels), name
    assert "THIRD_PARTY_LICENSES.md" in names


def test_install_enable_disable(linux_zip, tmp_path):
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "profile"))
    demo_out = tmp_path / "demo"
    proc = subprocess.run([sys.executable, str(ROOT / "tests/blender/install_check.py"), str(demo_out),
                           str(linux_zip)],
                          env=env, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    lines = [l for l in proc.stdout.splitlines() if l.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stdout[-2000:] + proc.stderr[-2000:]
    r = json.loads(lines[-1][len("RESULT "):])
    assert r["install"] == ["FINISHED"]
    assert r["enabled_after_install"]
    # Installed into the throwaway profile, not imported from this checkout.
    assert r["package_file"].startswith(str(tmp_path / "profile"))
    site = list((tmp_path / "profile" / "extensions" / ".local").glob("lib/python3*/site-packages"))
    assert site and (site[0] / "scipy").is_dir() and (site[0] / "mujoco").is_dir()
    assert (site[0] / "matplotlib").is_dir() and (site[0] / "PIL").is_dir() and (site[0] / "threadpoolctl.py").is_file()
    assert r["cli_registered"] and r["cli_version_rc"] == 0
    assert r["mujoco"] == "4.0.1"
    assert r["demo_rc"] == 0 and r["enabled_after_demo"]
    report = json.loads((demo_out / "report.json").read_text())
    assert report["extract"]["n_synergies"] == 2 and "study" in report and "optimise" in report
    assert (demo_out / "demo.blend").stat().st_size > 100_000
    from PIL import Image  # the demo's figures are matplotlib's (PNG text chunk "Software")

    with Image.open(demo_out / "study" / "dendrogram.png") as png:
        assert png.text["Software"].startswith("Matplotlib")
    assert r["operators"], "the extension registers no operators"
    assert not r["enabled_after_disable"]
    assert r["operators_after_disable"] == []
    assert r["cli_after_disable"] is None
    assert r["enabled_after_reenable"]
    assert r["operators_after_reenable"] == r["operators"]
    assert r["cli_after_reenable"]
