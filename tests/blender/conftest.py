"""Shared fixtures of the Blender tests (real bpy): register the extension once per session,
start each test that asks for it from an empty factory file, and a demo dataset on disk."""

import os
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

import synergist

ROOT = Path(__file__).resolve().parents[2]
SHARED_DATA = ROOT.parent / "shared" / "data"
# pytest runs in importlib mode: make tests/blender/layout_recorder.py importable.
sys.path.insert(0, str(Path(__file__).resolve().parent))


_EXIT = {}


def pytest_sessionfinish(session, exitstatus):
    _EXIT["status"] = int(exitstatus)


def pytest_unconfigure(config):
    # The bpy 4.2 module (make test-compat) crashes in its exit cleanup once properties with
    # Python callbacks were registered; the report is printed by now, so exit with pytest's status.
    if bpy.app.version < (4, 4, 0) and "status" in _EXIT:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT["status"])


@pytest.fixture(scope="session", autouse=True)
def registered():
    if not hasattr(bpy.types.Scene, "synergist"):
        synergist.register()
    yield


@pytest.fixture
def empty_scene(registered):
    """An empty factory-settings file (Synergist stays registered)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


@pytest.fixture
def ctl(empty_scene):
    """An Empty "ctl" in an empty file with the custom properties synergy_1, synergy_2 = 0."""
    ob = bpy.data.objects.new("ctl", None)
    empty_scene.collection.objects.link(ob)
    ob["synergy_1"] = 0.0
    ob["synergy_2"] = 0.0
    return ob


def simple_angles(W, C, rate_hz):
    """Stand-in joint angles (T x 3, rad) for the demo data: smooth functions of the C."""
    C = np.asarray(C)
    return np.stack([0.8 * C[0], 1.2 * C[0] - 0.4 * C[1], 0.3 * C[1]], axis=1)


@pytest.fixture(scope="session")
def demo_dataset(tmp_path_factory):
    """The demo C3D files (seed 0, 3 conditions x 6 trials) and their ground truth."""
    from synergist.demo import data as demo_data

    out = tmp_path_factory.mktemp("demo_data")
    path = demo_data.write_dataset(out, seed=0, angles_fn=simple_angles)
    return demo_data.load_truth(path)


def extract_demo(dataset, n_max=4, restarts=2):
    """Add the demo C3D files as recordings and run the extraction headless (same code as the
    operator); returns (controls object, compute result)."""
    from synergist.addon.scene import recordings as channel_ui, extract as extract_scene

    scene = bpy.context.scene
    scene.render.fps = 100
    files = sorted(str(Path(dataset["dir"]) / t["file"]) for t in dataset["trials"])
    channel_ui.add_recordings(bpy.context, files)
    s = scene.synergist
    s.character, s.n_max, s.restarts, s.seed = "Demo", n_max, restarts, 0
    result = extract_scene.compute(extract_scene.build_spec(bpy.context))
    obj = extract_scene.apply(bpy.context, result)
    return obj, result


@pytest.fixture(scope="session")
def extracted_blend(demo_dataset, tmp_path_factory, registered):
    """A .blend holding the demo extraction, and the compute result (made once per session)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    obj, result = extract_demo(demo_dataset)
    path = tmp_path_factory.mktemp("extracted") / "extracted.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path, result


@pytest.fixture
def extracted(extracted_blend):
    """Open the extracted demo .blend; returns (controls object, compute result)."""
    path, result = extracted_blend
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    from synergist.addon.scene import controls

    return controls.find_controls(bpy.context), result
