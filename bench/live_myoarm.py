"""Benchmark: a live update (addon/scene/live.py) with MyoArm vs the thesis arm, side by side.

Same scene for both: a Mixamo-like T-pose rig (tests/blender/rigs.py), a controls object keyed
with 2 synergies over the demo's six muscles (2 s at 100 fps, a key every 4 frames). A live
update after a c_1 key edit = fingerprint the keys, sample W(t), C, the rollout resumed at the
last checkpoint before the edited key's support (``sim.resume``; the old way, the whole clip
again, is timed beside it), rewrite the sim Action's keys (MyoArm: 7 DoF -> clavicle/upper arm/forearm/hand rotations;
the muscle paths are redrawn by Simulate only). Peer: the full Simulate of each model (MyoArm
with the muscle paths on). Prints medians (ms) and ratios.
Run: ``.venv/bin/python bench/live_myoarm.py [--repeats 10]``.
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

import bpy
import numpy as np

import synergist
from synergist.addon.scene import live, simulate as simulate_scene

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "blender"))
from planted_controls import key_planted_controls  # noqa: E402
from rigs import make_mixamo  # noqa: E402

from live import time_live_updates  # noqa: E402  (bench/live.py: the same edit-and-update loop)

T = 200
GOAL_MS = 33.0  # one frame at 30 fps (issue 20)


def build():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 100, 1.0
    scene.frame_start, scene.frame_end = 1, T
    rig = make_mixamo()
    W = np.array([[0.6, 0.1], [0.0, 0.3], [1.0, 0.0], [0.05, 0.4], [0.3, 0.0], [0.0, 0.3]])
    t = np.linspace(0, 1, T)
    C = np.stack([0.9 * np.clip(np.sin(np.pi * t) * 1.3, 0, 1), 0.2 + 0.2 * t])
    obj, _ = key_planted_controls(W, C, np.arange(0, T, 4).tolist() + [T - 1])
    scene.synergist.armature, scene.synergist.controls = rig, obj
    return scene, obj


MODELS = ("thesis", "myoarm")    # the arms timed, in this order
MUSCLE_PATHS = {"myoarm": True}  # the arms whose live update also redraws the muscle-path curves


def run(scene, obj, model, repeats):
    s = scene.synergist_sim
    s.model, s.muscle_paths = model, MUSCLE_PATHS.get(model, False)
    t_full = []
    for _ in range(max(3, repeats // 3)):
        t0 = time.perf_counter()
        simulate_scene.simulate_scene(scene)
        t_full.append((time.perf_counter() - t0) * 1000.0)
    rollout_ms = s.sim_seconds * 1000.0
    out = {}
    for resume in (False, True):  # the old live update (the whole clip again), then the resumed one
        live.set_resume(resume)
        live.enable(scene)
        t_live, _ = time_live_updates(scene, obj, repeats)
        live.disable()
        out[resume] = (statistics.median(t_live), max(t_live))
    live.set_resume(True)
    return out[True] + out[False] + (statistics.median(t_full[1:]), rollout_ms)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=10)
    args = ap.parse_args()
    synergist.register()
    rows = {}
    for model in MODELS:
        scene, obj = build()
        rows[model] = run(scene, obj, model, args.repeats)
    print(f"clip {T} frames at 100 fps (2 s), repeats {args.repeats}, edit: the middle c_1 key; medians in ms")
    print(f"{'model':8s} {'live (resumed)':>15s} {'(max)':>7s} {'live (whole clip)':>18s} {'(max)':>7s} "
          f"{'old/new':>8s} {'full Simulate':>14s} {'compute (s_sim)':>16s}")
    for m, (ml, mx, ol, ox, mf, ro) in rows.items():
        print(f"{m:8s} {ml:15.1f} {mx:7.1f} {ol:18.1f} {ox:7.1f} {ol / ml:8.2f} {mf:14.1f} {ro:16.1f}")
    print(f"ratio myoarm / thesis live update  {rows['myoarm'][0] / rows['thesis'][0]:.1f}")
    ok = rows["myoarm"][0] <= GOAL_MS
    print(f"goal: MyoArm live update <= {GOAL_MS:g} ms median (one frame at 30 fps): "
          f"{'met' if ok else 'NOT met'} ({rows['myoarm'][0]:.1f} ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
