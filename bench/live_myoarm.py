"""Benchmark: a live update (addon/scene/live.py) with MyoArm vs the thesis arm, side by side.

Same scene for both: a Mixamo-like T-pose rig (tests/blender/rigs.py), a controls object keyed
with 2 synergies over the demo's six muscles (2 s at 100 fps, a key every 4 frames). A live
update after a c_1 key edit = fingerprint the keys, sample W(t), C, the rollout resumed at the
last checkpoint before the edited key's support (``sim.resume``; the old way, the whole clip
again, is timed beside it), rewrite the sim Action's keys (MyoArm: 7 DoF -> clavicle/upper arm/forearm/hand rotations;
the muscle paths are redrawn by Simulate only). Peer: the full Simulate of each model (MyoArm
with the muscle paths on). Prints medians (ms) and ratios.

MyoArm also as the UI updates it, the shown frame first (``live.update_now(shown_first=True)``:
the rollout up to the scene's current frame, then the rest of the clip once the edits pause,
``live.finish``): with the playhead at the edited key (where an animator looks while dragging
it) and at the clip's last frame (the worst case: the whole tail first), and the time of
finishing the clip after that.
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


def _editor(obj):
    """(edit(k): the k-th edit of the middle c_1 key, alternately x1.05 and x0.9 of its first
    value; the key's frame)."""
    from synergist.addon.bridge import fcurves
    from synergist.addon.scene import controls as ctl

    def c1():  # fetched anew: other handlers may rewrite the Action's curves (stale pointers)
        c = fcurves.find(fcurves.active_action(obj), ctl.path(ctl.synergy_prop(1)), id_data=obj)
        return c, c.keyframe_points[len(c.keyframe_points) // 2]

    base = float(c1()[1].co.y)
    frame = int(round(c1()[1].co.x))

    def edit(k):
        c, key = c1()
        key.co.y = base * (0.9 if k % 2 else 1.05)
        c.update()
    return edit, frame


def run(scene, obj, model, repeats):
    """{way: (median ms, max ms)} of each way of updating, the ways interleaved edit by edit (this
    machine's speed drifts within a run): 'resumed' (all at once), 'whole clip' (the method
    before issue 20), MyoArm also 'at key' / 'at end' (the shown frame first with the playhead at
    the edited key / the clip's end) and 'finish key' / 'finish end' (the rest of the clip after
    them); 'simulate' (the full Simulate, MyoArm with the muscle paths) and 'rollout' (its s_sim)."""
    s = scene.synergist_sim
    s.model, s.muscle_paths = model, MUSCLE_PATHS.get(model, False)
    t_full = []
    for _ in range(max(3, repeats // 3)):
        t0 = time.perf_counter()
        simulate_scene.simulate_scene(scene)
        t_full.append((time.perf_counter() - t0) * 1000.0)
    rollout_ms = s.sim_seconds * 1000.0
    edit, key_frame = _editor(obj)
    ways = [("resumed", None), ("whole clip", None)]
    if model == "myoarm":
        ways += [("at key", key_frame), ("at end", scene.frame_end)]
    t = {w: [] for w, _ in ways}
    t["finish key"], t["finish end"] = [], []
    live.enable(scene)
    k = 0
    for _ in range(repeats):
        for way, frame in ways:
            live.set_resume(way != "whole clip")  # drops the last output: one untimed update first
            if way != "whole clip":
                edit(k)
                k += 1
                live.update_now(scene)
            scene.frame_set(frame if frame is not None else scene.frame_start)
            edit(k)
            k += 1
            t0 = time.perf_counter()
            ms = live.update_now(scene, shown_first=frame is not None)
            t[way].append((time.perf_counter() - t0) * 1000.0)
            assert ms is not None, f"the edit was not detected ({way}, {live.last_error()})"
            if frame is not None:
                t0 = time.perf_counter()
                live.finish(scene)
                t["finish " + way[3:]].append((time.perf_counter() - t0) * 1000.0)
    live.disable()
    live.set_resume(True)
    scene.frame_set(scene.frame_start)
    out = {w: (statistics.median(v), max(v)) for w, v in t.items() if v}
    out["simulate"], out["rollout"] = (statistics.median(t_full[1:]), 0.0), (rollout_ms, 0.0)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=10)
    args = ap.parse_args()
    synergist.register()
    rows = {}
    for model in MODELS:
        scene, obj = build()
        rows[model] = run(scene, obj, model, args.repeats)
    print(f"clip {T} frames at 100 fps (2 s), repeats {args.repeats}, edit: the middle c_1 key; medians in ms "
          "(the ways of updating interleaved edit by edit)")
    print(f"{'model':8s} {'live (resumed)':>15s} {'(max)':>7s} {'live (whole clip)':>18s} {'(max)':>7s} "
          f"{'old/new':>8s} {'full Simulate':>14s} {'compute (s_sim)':>16s}")
    for m, r in rows.items():
        (ml, mx), (ol, ox) = r["resumed"], r["whole clip"]
        print(f"{m:8s} {ml:15.1f} {mx:7.1f} {ol:18.1f} {ox:7.1f} {ol / ml:8.2f} {r['simulate'][0]:14.1f} "
              f"{r['rollout'][0]:16.1f}")
    print(f"ratio myoarm / thesis live update  {rows['myoarm']['resumed'][0] / rows['thesis']['resumed'][0]:.1f}")
    my = rows["myoarm"]
    print("myoarm, the shown frame first (the UI's live update), then the rest of the clip once the edits pause:")
    print(f"  {'playhead':20s} {'shown frame':>12s} {'(max)':>7s} {'whole clip / shown':>19s} {'rest of the clip':>17s}")
    for way, where in (("at key", "at the edited key"), ("at end", "at the clip's end")):
        ms, mx = my[way]
        print(f"  {where:20s} {ms:12.1f} {mx:7.1f} {my['whole clip'][0] / ms:19.2f} "
              f"{my['finish ' + way[3:]][0]:17.1f}")
    for what, ms in (("all at once (resumed)", my["resumed"][0]),
                     ("shown frame first, playhead at the edited key", my["at key"][0]),
                     ("shown frame first, playhead at the clip's end", my["at end"][0])):
        print(f"goal: MyoArm live update <= {GOAL_MS:g} ms median (one frame at 30 fps), {what}: "
              f"{'met' if ms <= GOAL_MS else 'NOT met'} ({ms:.1f} ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
