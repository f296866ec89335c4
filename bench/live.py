"""Benchmark: one live update of the Blender simulation (addon/scene/live.py) for the demo throw.

The demo arm keyed from the planted synergies' motion (2 s at 100 Hz), its controls object
keyed with the planted W and reduced C (tolerance 0.01). A live update after a key edit =
fingerprint the controls' keys, sample W(t) and C from the F-curves, one MuJoCo rollout of
the clip, rewrite the sim Action's keys in place. Peer: the full Simulate path
(simulate_scene.simulate_scene: gather everything, compile the model if needed, rebuild the
sim Action as a copy of the target). Prints the medians (ms) and the ratio; the requirement
is < 100 ms per update. Run: ``.venv/bin/python bench/live.py [--repeats 30]``.
"""

import argparse
import statistics
import sys
import time
from pathlib import Path


import synergist
from synergist.addon.scene import controls as ctl, live, simulate as simulate_scene
from synergist.addon.bridge import fcurves

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "blender"))
from test_simulate_blender import build_demo_scene  # noqa: E402  (the tests' demo scene)


def time_live_updates(scene, obj, repeats, after=None):
    """Times (ms) of ``repeats`` live updates of ``scene`` (live mode on), each after an edit of
    the middle key of ``obj``'s c_1 (alternately x1.05 and x0.9 of its value); ``after()`` runs
    and is timed after each update. Returns (live update times, ``after`` times)."""
    def c1_key():  # fetched anew: other handlers may rewrite the Action's curves (stale pointers)
        c1 = fcurves.find(fcurves.active_action(obj), ctl.path(ctl.synergy_prop(1)), id_data=obj)
        return c1, c1.keyframe_points[len(c1.keyframe_points) // 2]

    base = float(c1_key()[1].co.y)
    t_live, t_after = [], []
    for k in range(repeats):
        c1, key = c1_key()
        key.co.y = base * (0.9 if k % 2 else 1.05)
        c1.update()
        t0 = time.perf_counter()
        ms = live.update_now(scene)
        t_live.append((time.perf_counter() - t0) * 1000.0)
        assert ms is not None, f"the edit was not detected (k={k}, {base}, {key.co.y}, {live.last_error()})"
        if after is not None:
            t0 = time.perf_counter()
            after()
            t_after.append((time.perf_counter() - t0) * 1000.0)
    return t_live, t_after


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=30)
    args = ap.parse_args()
    synergist.register()
    scene, rig, obj, mocap, q = build_demo_scene(tol=0.01)
    simulate_scene.simulate_scene(scene)
    live.enable(scene)
    t_live, t_full = time_live_updates(scene, obj, args.repeats, after=lambda: simulate_scene.simulate_scene(scene))
    live.disable()
    ml, mf = statistics.median(t_live), statistics.median(t_full)
    print(f"frames {scene.frame_end - scene.frame_start + 1} at {scene.render.fps} fps, repeats {args.repeats}")
    print(f"live update (edit -> rig updated)  median {ml:.2f} ms  (max {max(t_live):.2f} ms; limit 100 ms)")
    print(f"peer: full Simulate                median {mf:.2f} ms")
    print(f"ratio full / live                  {mf / ml:.2f}")
    print(f"one MuJoCo rollout of the clip     {scene.synergist_sim.sim_seconds * 1000:.2f} ms")
    return 0 if ml < 100.0 else 1


if __name__ == "__main__":
    sys.exit(main())
