"""Live updates resume the last rollout where the edited key's support begins and equal a full
re-simulation (to 1e-9), on both arms (issue 20; speed: bench/live_myoarm.py)."""

import numpy as np

from synergist.addon.bridge import fcurves
from synergist.addon.scene import controls as ctl, live, simulate as simulate_scene

from test_myoarm_rig import _myoarm_scene
from test_simulate_blender import build_demo_scene


def _edit(obj, k, scale):
    """Scale the k-th key of c_1 (its handles with it)."""
    c1 = fcurves.find(fcurves.active_action(obj), ctl.path(ctl.synergy_prop(1)), id_data=obj)
    key = c1.keyframe_points[k]
    key.co.y = float(np.clip(key.co.y * scale, 0.0, 1.0))
    key.handle_left.y = key.handle_right.y = key.co.y
    c1.update()
    return float(key.co.x)


def _resumed_updates_equal_full(scene, obj, fields):
    live.enable(scene)
    try:
        first = live.last_output()
        assert first is not None and not first.run.resumed
        n = len(fcurves.find(fcurves.active_action(obj), ctl.path(ctl.synergy_prop(1)), id_data=obj).keyframe_points)
        for k, scale in ((n // 2, 1.15), (n // 3, 0.8), (2 * n // 3, 1.1)):
            frame = _edit(obj, k, scale)
            assert live.update_now(scene) is not None and live.last_error() == ""
            out = live.last_output()
            start = scene.frame_start
            # resumed: not from the start, and no later than the edited key's previous neighbour
            assert out.run.resumed and 0 < out.run.restart <= frame - start
            full = simulate_scene.compute(simulate_scene.gather(scene))
            assert not full.run.resumed
            for f in fields:
                a, b = getattr(out, f), getattr(full, f)
                if isinstance(a, dict):
                    gap = max(np.abs(a[s] - b[s]).max() for s in a)
                else:
                    gap = np.abs(a - b).max()
                assert gap <= 1e-9, (f, k, gap)
            assert np.abs(out.run.states - full.run.states).max() <= 1e-9
            assert np.abs(out.run.states - first.run.states).max() > 1e-6  # the edit moved the arm
        # the keys the resumed updates baked (spliced quaternions and values) are a full Simulate's
        s = scene.synergist_sim
        rig = scene.synergist.armature
        live_keys = {(fc.data_path, fc.array_index): fcurves.read_keys(fc)[1].copy()
                     for fc in fcurves.all_fcurves(s.sim_action, rig) if fc.data_path.startswith("pose.bones")}
    finally:
        live.disable()
    action, _ = simulate_scene.simulate_scene(scene)
    full_keys = {(fc.data_path, fc.array_index): fcurves.read_keys(fc)[1]
                 for fc in fcurves.all_fcurves(action, rig) if fc.data_path.startswith("pose.bones")}
    assert live_keys.keys() == full_keys.keys() and live_keys
    for k in live_keys:
        np.testing.assert_allclose(live_keys[k], full_keys[k], atol=1e-6, err_msg=str(k))


def test_thesis_live_update_resumes_and_equals_a_full_simulation():
    scene, rig, obj, mocap, q = build_demo_scene(tol=0.01)
    simulate_scene.simulate_scene(scene)
    _resumed_updates_equal_full(scene, obj, ["q"])


def test_myoarm_live_update_resumes_and_equals_a_full_simulation(empty_scene):
    rig, obj, act = _myoarm_scene(empty_scene)
    simulate_scene.simulate_scene(empty_scene)
    _resumed_updates_equal_full(empty_scene, obj, ["q", "local"])
