"""The layout's rules: bpy-free science, relative imports, the command-line front end."""

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from synergist.errors import SynergistError

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
PACKAGE_DIRS = ["analysis", "sim", "workflows", "addon", "operators", "panels", "cli", "demo"]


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


# --- the layer rules between top-level packages (issue 17) ---

SEAM = "addon.blend_inputs"  # the one seam between cli and the Blender layer
ROOT_PKG = "<root>"  # the package root's __init__.py


def _module_name(path):
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _edges():
    """[(module, imported module, line, lazy)] for every relative import of the package (module
    level or inside a function: ``lazy``), the root's own files included; the package root's
    ``__init__`` is the module ''. An import names the deepest module of ours it reaches."""
    paths = sorted(ROOT.glob("*.py")) + list(_sources(*PACKAGE_DIRS))
    modules = {_module_name(p): p for p in paths}
    edges = []
    for mod, path in modules.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        lazy = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
                for n in ast.walk(f)}
        pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for node in ast.walk(tree):
            if not isinstance(node, ast.ImportFrom) or not node.level:
                continue
            base = pkg.split(".") if pkg else []
            assert node.level - 1 <= len(base), f"{path.relative_to(ROOT)}:{node.lineno}: import above the package"
            base = base[:len(base) - (node.level - 1)]
            full = ".".join(base + ([node.module] if node.module else []))
            for alias in node.names:
                target = f"{full}.{alias.name}".strip(".")
                target = target if target in modules else full
                while target and target not in modules:
                    target = target.rpartition(".")[0]
                if target != mod:
                    edges.append((mod, target, node.lineno, id(node) in lazy, alias.name))
    return edges


def _top(mod):
    return mod.split(".")[0] if mod else ROOT_PKG


ALLOWED = {  # top-level package -> the top-level packages / root modules it may import
    "analysis": {"analysis", "errors", "defaults"},
    "sim": {"sim", "analysis", "errors", "defaults"},
    "workflows": {"workflows", "sim", "analysis", "errors", "defaults"},  # above the science, below addon / cli
}


def _rule_violations(edges):
    """Lines naming each import that breaks a layer rule (empty: none)."""
    out = []
    for mod, target, line, lazy, name in edges:
        a, b = _top(mod), _top(target)
        if a in ALLOWED and b not in ALLOWED[a]:
            out.append(f"{mod}:{line} imports {target or ROOT_PKG}: {a} may import only {sorted(ALLOWED[a])}")
        if a == "cli" and b == "addon" and target != SEAM:
            out.append(f"{mod}:{line} imports {target}: cli reaches the Blender layer only through {SEAM}")
        if target == "" and name in ("register", "unregister") and mod != SEAM:
            out.append(f"{mod}:{line} imports the package root's {name}: only {SEAM} may")
    return out


def _package_cycles(edges):
    """The circles of the graph between top-level packages (and the root's own modules), the
    root's lazy register()/unregister() left out: it is where addon and cli are wired together."""
    graph = {}
    for mod, target, line, lazy, name in edges:
        a, b = _top(mod), _top(target)
        if a != b and a != ROOT_PKG:
            graph.setdefault(a, set()).add(b)
    state, cycles = {}, []

    def visit(node, path):
        state[node] = "open"
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == "open":
                cycles.append(" -> ".join(path[path.index(dep):] + [dep]))
            elif dep not in state:
                visit(dep, path + [dep])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    return cycles


def test_layer_rules_can_fail():
    """The checks below see the imports the code held before issue 17."""
    old = [("analysis.motion_synergies", "sim.thesis.simulate", 1, True, "simulate"),
           ("sim.trials", "workflows.report", 1, False, "report"),
           ("cli.optimise", "addon.scene.optimise", 1, True, "optimise"),
           ("addon.scene.optimise", "", 1, True, "register")]
    assert len(_rule_violations(old)) == 4
    assert _rule_violations([("cli.simulate", SEAM, 1, True, "blend_inputs"),
                             (SEAM, "", 1, True, "register"), ("sim.cmc", "analysis.metrics", 1, False, "metrics"),
                             ("analysis.nmf", "errors", 1, False, "SynergistError")]) == []
    circle = [("addon.registration", "cli", 1, True, "blender_handler"), ("cli.optimise", SEAM, 1, True, "x")]
    assert _package_cycles(circle) == ["addon -> cli -> addon"]
    assert _package_cycles([("", "addon.registration", 1, True, "registration"),
                            (SEAM, "", 1, True, "register")]) == []


def test_layer_rules():
    """analysis imports nothing of ours but errors, defaults and itself; sim only sim, analysis,
    errors, defaults; workflows only those and itself; cli reaches addon only through the seam;
    only the seam imports the package root's register."""
    edges = _edges()
    assert {(m, t) for m, t, *_ in edges} >= {("cli.simulate", SEAM), ("sim.cmc", "analysis.metrics")}
    assert _rule_violations(edges) == []
    doc = ast.get_docstring(ast.parse((ROOT / "addon" / "blend_inputs.py").read_text()))
    assert "the one seam between the command line" in " ".join(doc.lower().split())


def test_no_package_circle():
    """The graph between top-level packages is acyclic; the one exception, the package root's
    register()/unregister() (it wires addon and cli together: the CLI command, and the batch
    engine into addon/seams.py), imports only inside them."""
    edges = _edges()
    root = [(t, line) for m, t, line, lazy, _ in edges if m == "" and not lazy]
    assert root == []
    # it hands addon what it needs of cli: the CLI command handler and the batch engine (addon/seams.py)
    assert {t for m, t, *_ in edges if m == ""} == {"addon.registration", "addon.seams", "cli", "cli.batch_run",
                                                    "cli.batch_steps"}
    assert not any(m.startswith("addon") and _top(t) == "cli" for m, t, *_ in edges)
    assert _package_cycles(edges) == []


# --- one of each: the convergence signal (sim/solver.py) and the key grid (sim/keys.py) ---

def _key_grid_idioms(source):
    """Lines that build "keys every n samples plus the last" by hand: ``kf if kf[-1] == n - 1 else
    ...``, ``np.append(kf, n - 1)``, ``np.r_[np.arange(...), n - 1]``."""
    def minus_one(node):
        return isinstance(node, ast.BinOp) and isinstance(node.op, ast.Sub) and \
            isinstance(node.right, ast.Constant) and node.right.value == 1

    found = []
    for n in ast.walk(ast.parse(source)):
        if isinstance(n, ast.Compare) and isinstance(n.left, ast.Subscript) and len(n.comparators) == 1 and \
                isinstance(n.ops[0], ast.Eq) and minus_one(n.comparators[0]) and \
                isinstance(n.left.slice, ast.UnaryOp) and getattr(n.left.slice.operand, "value", None) == 1:
            found.append(n.lineno)
        elif isinstance(n, ast.Call) and getattr(n.func, "attr", None) == "append" and len(n.args) == 2 \
                and minus_one(n.args[1]):
            found.append(n.lineno)
        elif isinstance(n, ast.Subscript) and getattr(n.value, "attr", None) == "r_" and \
                isinstance(n.slice, ast.Tuple) and any(minus_one(e) for e in n.slice.elts) and \
                any(isinstance(e, ast.Call) and getattr(e.func, "attr", None) == "arange" for e in n.slice.elts):
            found.append(n.lineno)
    return found


def test_one_convergence_signal_and_one_key_grid():
    assert _key_grid_idioms("kf = np.arange(0, T, s)\nkf = kf if kf[-1] == T - 1 else np.append(kf, T - 1)\n")
    assert _key_grid_idioms("kf = np.unique(np.r_[np.arange(0, n, max(int(k), 1)), n - 1])\n")
    assert not _key_grid_idioms("kf = K.key_grid(T, step)\nlast = q[-1]\n")
    converged, grids = [], []
    for p in _sources(*PACKAGE_DIRS):
        tree = ast.parse(p.read_text())
        converged += [f"{p.relative_to(ROOT)}:{n.lineno}" for n in ast.walk(tree)
                      if isinstance(n, ast.ClassDef) and "converged" in n.name.lower()]
        if p != ROOT / "sim" / "keys.py":
            grids += [f"{p.relative_to(ROOT)}:{line}" for line in _key_grid_idioms(p.read_text())]
    assert len(converged) == 1 and converged[0].startswith("sim/solver.py:"), converged
    assert grids == [], "key grids by hand: use sim.keys.key_grid"
    from synergist.sim import keys

    np.testing.assert_array_equal(keys.key_grid(11, 5), [0, 5, 10])
    np.testing.assert_array_equal(keys.key_grid(12, 5), [0, 5, 10, 11])
    np.testing.assert_array_equal(keys.key_grid(1, 3), [0])
    for bad in (0, -2, 2.5):
        with pytest.raises(SynergistError, match="key step"):
            keys.key_grid(10, bad)
