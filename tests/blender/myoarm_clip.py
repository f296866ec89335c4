"""Test helper (real bpy): a short MyoArm clip on a Mixamo-like rig, and MyoArm's fast build for
Simulate, From Motion and Throw to Target.

The clip is MyoArm's own Simulate of planted controls (the demo's six EMG names, two synergies:
biceps with the anterior deltoid, then the triceps with the posterior deltoid and the wrist
extensors), baked onto the rig and copied into the target Action "clip": a motion MyoArm can make
from its reference pose, where Simulate starts."""

import bpy
import numpy as np
import pytest

from synergist.addon.bridge import fcurves
from synergist.addon.scene import simulate as simulate_scene
from synergist.addon.scene.arms.myoarm import simulate as simulate_myoarm

from planted_controls import key_planted_controls
from rigs import make_mixamo

T = 100  # frames at 100 fps: a 1 s clip
_FAST = {}


def fast_arm():
    """MyoArm's fast build (girdle coupled, no finger muscles, 5 ms steps), built once."""
    if "arm" not in _FAST:
        from synergist.sim.arm import load_arm

        _FAST["arm"] = load_arm("myoarm", girdle="coupled", hand_muscles="none", timestep_s=0.005)
    return _FAST["arm"]


@pytest.fixture
def fast_myoarm(monkeypatch):
    """Simulate, From Motion and Throw to Target on MyoArm's fast build (the scene's model)."""
    monkeypatch.setattr(simulate_myoarm, "arm", lambda scalings="": fast_arm())
    return fast_arm()


def planted():
    """W (6 demo muscles x 2), C (2 x T) of the clip."""
    W = np.array([[0.6, 0.1], [0.0, 0.3], [1.0, 0.0], [0.05, 0.4], [0.3, 0.0], [0.0, 0.3]])
    t = np.linspace(0, 1, T)
    C = np.stack([0.9 * np.clip(np.sin(np.pi * t) * 1.3, 0, 1), 0.2 + 0.2 * t])
    return W, C


def myoarm_clip_scene():
    """A fresh file at 100 fps, frames 1..T, a Mixamo rig, planted controls, the MyoArm model, and
    the target Action "clip" (the planted controls' MyoArm Simulate). Returns (scene, rig,
    controls, controls' Action, clip Action, the clip's seven coordinates T x 7 rad)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 100, 1.0
    scene.frame_start, scene.frame_end = 1, T
    rig = make_mixamo()
    W, C = planted()
    controls, act = key_planted_controls(W, C, np.arange(0, T, 4).tolist() + [T - 1])
    scene.synergist.armature, scene.synergist.controls = rig, controls
    s = scene.synergist_sim
    s.model = "myoarm"
    action, out = simulate_scene.simulate_scene(scene)
    clip = action.copy()
    clip.name = "clip"
    s.target_action = clip
    fcurves.assign(rig, clip)
    return scene, rig, controls, act, clip, np.asarray(out.q)
