"""The layout's rules: bpy-free science, relative imports, the command-line front end."""

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
PACKAGE_DIRS = ["analysis", "sim", "addon", "operators", "panels"]


def _sources(*dirs):
    for d in dirs:
        yield from sorted((ROOT / d).rglob("*.py"))


def _imports(path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node, alias.name
        elif isinstance(node, ast.ImportFrom):
            yield node, ("." * node.level) + (node.module or "")


def test_science_never_imports_bpy():
    offenders = [f"{p.relative_to(ROOT)}: {name}" for p in _sources("analysis", "sim")
                 for _, name in _imports(p) if name.split(".")[0] in ("bpy", "bpy_extras", "mathutils")]
    assert offenders == []


def test_relative_imports_only_inside_the_package():
    offenders = [f"{p.relative_to(ROOT)}: {name}" for p in _sources(*PACKAGE_DIRS)
                 for _, name in _imports(p) if name.split(".")[0] == "synergist"]
    offenders += [f"{p.name}: {name}" for p in ROOT.glob("*.py") for _, name in _imports(p)
                  if name.split(".")[0] == "synergist"]
    assert offenders == []


def test_core_imports_without_bpy_from_any_directory(tmp_path):
    code = ("import importlib, pkgutil, sys\n"
            "import synergist.analysis, synergist.sim\n"
            "for pkg in (synergist.analysis, synergist.sim):\n"
            "    for m in pkgutil.iter_modules(pkg.__path__):\n"
            "        importlib.import_module(pkg.__name__ + '.' + m.name)\n"
            "print(sorted(k for k in sys.modules if k.split('.')[0] in ('bpy', 'bpy_extras', 'mathutils')))\n")
    proc = subprocess.run([PY, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip().splitlines()[-1] == "[]"


def _cli(*args, cwd=None):
    return subprocess.run([PY, "-m", "synergist", *args], cwd=cwd or ROOT, capture_output=True,
                          text=True, timeout=300)


def test_help_lists_the_verbs():
    from synergist.addon.cli import VERBS

    proc = _cli("--help")
    assert proc.returncode == 0
    for verb in ("demo", "version"):
        assert verb in VERBS and verb in proc.stdout
    for verb in VERBS:
        assert verb in proc.stdout


def test_every_verb_has_help():
    from synergist.addon.cli import VERBS

    for verb in VERBS:
        proc = _cli(verb, "--help")
        assert proc.returncode == 0, (verb, proc.stderr)
        assert f"synergist {verb}" in proc.stdout


def test_version_verb(tmp_path):
    proc = _cli("version", cwd=tmp_path)
    assert proc.returncode == 0
    lines = dict(l.split(" ", 1) for l in proc.stdout.strip().splitlines())
    assert lines["blender"].startswith("5.0") and lines["mujoco"] == "4.0.1"


def test_errors_are_one_line_without_traceback(tmp_path):
    proc = _cli("frobnicate")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "frobnicate" in proc.stderr
    proc = _cli("demo", "--bogus-flag")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr


def test_manifest_is_consistent():
    import tomllib

    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    assert manifest["schema_version"] == "1.0.0" and manifest["id"] == "synergist"
    assert manifest["blender_version_min"] == "4.2.0"
    assert "files" in manifest["permissions"]
    wheels = [Path(w).name for w in manifest["wheels"]]
    assert not any(w.startswith("numpy") for w in wheels)
    for plat in ("manylinux", "win_amd64", "macosx"):
        for py in ("cp311", "cp313"):
            assert any(plat in w and py in w and w.startswith("scipy") for w in wheels), (plat, py)
            assert any(plat in w and py in w and w.startswith("mujoco_core") for w in wheels), (plat, py)
    from synergist import __version__

    assert manifest["version"] == __version__
