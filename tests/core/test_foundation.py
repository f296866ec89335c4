"""The layout's rules: bpy-free science, relative imports, the command-line front end."""

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
PACKAGE_DIRS = ["analysis", "sim", "addon", "cli", "demo"]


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


def _bpy_modules_after(imports, cwd):
    """The bpy modules loaded after running the Python lines ``imports`` in a fresh process."""
    code = ("import importlib, pkgutil, sys\n" + imports +
            "print(sorted(k for k in sys.modules if k.split('.')[0] in ('bpy', 'bpy_extras', 'mathutils')))\n")
    proc = subprocess.run([PY, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout.strip().splitlines()[-1]


def test_core_imports_without_bpy_from_any_directory(tmp_path):
    imports = ("import synergist.analysis, synergist.sim\n"
               "for pkg in (synergist.analysis, synergist.sim):\n"
               "    for m in pkgutil.iter_modules(pkg.__path__):\n"
               "        importlib.import_module(pkg.__name__ + '.' + m.name)\n")
    assert _bpy_modules_after(imports, tmp_path) == "[]"


def _cli(*args, cwd=None):
    return subprocess.run([PY, "-m", "synergist", *args], cwd=cwd or ROOT, capture_output=True,
                          text=True, timeout=300)


def test_help_lists_the_verbs():
    from synergist.cli import VERBS

    proc = _cli("--help")
    assert proc.returncode == 0
    for verb in ("demo", "version"):
        assert verb in VERBS and verb in proc.stdout
    for verb in VERBS:
        assert verb in proc.stdout


def test_every_verb_has_help():
    from synergist.cli import VERBS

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


def _module_graph(*dirs):
    """{module: modules it imports} over the package's own relative imports (also the ones
    inside functions), from the source (nothing is imported)."""
    def name(path):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)

    modules = {name(p): p for p in _sources(*dirs)}
    graph = {}
    for mod, path in modules.items():
        pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        deps = set()
        for node, _ in _imports(path):
            if not isinstance(node, ast.ImportFrom) or not node.level:
                continue
            base = pkg.split(".") if pkg else []
            base = base[:len(base) - (node.level - 1)]
            full = ".".join(base + ([node.module] if node.module else []))
            for alias in node.names:
                target = f"{full}.{alias.name}" if f"{full}.{alias.name}".strip(".") in modules else full
                target = target.strip(".")
                while target and target not in modules:
                    target = target.rpartition(".")[0]
                if target and target != mod:
                    deps.add(target)
        graph[mod] = deps
    return graph


def test_no_import_circle():
    graph = _module_graph(*PACKAGE_DIRS)
    assert {"addon.scene.live", "addon.props.sim", "addon.scene.simulate"} <= set(graph)
    assert "addon.scene.live" not in graph["addon.props.sim"]  # the circle of issue 10
    state, cycles = {}, []

    def visit(mod, path):
        state[mod] = "open"
        for dep in sorted(graph[mod]):
            if state.get(dep) == "open":
                cycles.append(" -> ".join(path[path.index(dep):] + [dep]) if dep in path else dep)
            elif dep not in state:
                visit(dep, path + [dep])
        state[mod] = "done"

    for mod in sorted(graph):
        if mod not in state:
            visit(mod, [mod])
    assert cycles == []


def test_cli_and_demo_core_import_without_bpy(tmp_path):
    imports = ("import synergist.cli\n"
               "for m in pkgutil.iter_modules(synergist.cli.__path__):\n"
               "    importlib.import_module('synergist.cli.' + m.name)\n"
               "for m in ('data', 'targets', 'study', 'core_stages', 'pipeline'):\n"
               "    importlib.import_module('synergist.demo.' + m)\n")
    assert _bpy_modules_after(imports, tmp_path) == "[]"
