"""Live updates resume the last rollout where the edited key's support begins and equal a full
re-simulation (to 1e-9), on both arms (issue 20; speed: bench/live_myoarm.py)."""

import numpy as np

from synergist.addon.bridge import fcurves
from synergist.addon.scene import controls as ctl, live, simulate as simulate_scene

from test_myoarm_rig import T, _myoarm_scene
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


def _pose_keys(scene):
    s = scene.synergist_sim
    rig = scene.synergist.armature
    return {(fc.data_path, fc.array_index): fcurves.read_keys(fc)[1].copy()
            for fc in fcurves.all_fcurves(s.sim_action, rig) if fc.data_path.startswith("pose.bones")}


def _world_bones(scene, frame):
    """World-space matrices of the driven arm bones as Blender evaluates the rig at ``frame``."""
    import bpy

    rig = scene.synergist.armature
    scene.frame_set(frame)
    ev = rig.evaluated_get(bpy.context.evaluated_depsgraph_get())
    return {b.name: np.array(ev.matrix_world @ b.matrix) for b in ev.pose.bones}


def test_myoarm_live_update_shows_the_current_frame_first_then_finishes_the_clip(empty_scene):
    """In the UI a MyoArm live update simulates up to the shown frame, keys it, and finishes the
    clip once the edits pause (``live.finish``, a timer in the UI): the shown frame's rig is the
    full re-simulation's at once (the evaluated world-space bones), the later frames keep the last
    update's keys until the clip is finished, a second edit before that resumes within what was
    simulated, and the finished clip equals a full re-simulation (1e-9) and a Simulate's keys."""
    scene = empty_scene
    rig, obj, act = _myoarm_scene(scene)
    simulate_scene.simulate_scene(scene)
    live.enable(scene)
    try:
        n = len(fcurves.find(fcurves.active_action(obj), ctl.path(ctl.synergy_prop(1)), id_data=obj).keyframe_points)
        before = _pose_keys(scene)
        key_frame = _edit(obj, n // 2, 1.2)
        shown = int(key_frame) + 6
        scene.frame_set(shown)
        assert live.update_now(scene, shown_first=True) is not None and live.last_error() == ""
        out = live.last_output()
        hi = out.run.valid + 1  # frames [0, hi) simulated
        assert not out.run.complete and shown - scene.frame_start < hi < T - 20
        full = simulate_scene.compute(simulate_scene.gather(scene))
        for seg in full.local:
            assert np.abs(out.local[seg][:hi] - full.local[seg][:hi]).max() <= 1e-9
        keys = _pose_keys(scene)
        for k in keys:
            np.testing.assert_array_equal(keys[k][hi:], before[k][hi:])  # not simulated yet: the last keys
        assert max(np.abs(keys[k][:hi] - before[k][:hi]).max() for k in keys) > 1e-4  # the edit shows
        live_world = _world_bones(scene, shown)
        # our own key writes retrigger the depsgraph handler: without an edit nothing runs (no
        # loop of updates) and the clip waits for its finishing timer
        assert live.update_now(scene, shown_first=True) is None and live.update_now(scene) is None
        assert live.last_output() is out
        # a second edit before the clip is finished: resumes within the frames simulated
        key2 = _edit(obj, 2 * n // 3, 0.8)
        assert key2 - scene.frame_start > hi
        assert live.update_now(scene, shown_first=True) is not None
        second = live.last_output()
        assert second.run.resumed and second.run.restart <= hi - 1
        ms_shown = scene.synergist_sim.live_ms
        live._finish_tick()  # the UI's timer once the edits pause
        assert live.finish(scene) is None  # finished once
        assert scene.synergist_sim.live_ms == ms_shown  # the panel shows edit -> shown frame
        done = live.last_output()
        assert done.run.complete
        full = simulate_scene.compute(simulate_scene.gather(scene))
        assert np.abs(done.run.states - full.run.states).max() <= 1e-9
        for seg in full.local:
            assert np.abs(done.local[seg] - full.local[seg]).max() <= 1e-9
        assert done.r2 == full.r2
        live_keys = _pose_keys(scene)
    finally:
        live.disable()
    action, _ = simulate_scene.simulate_scene(scene)
    full_keys = _pose_keys(scene)
    assert live_keys.keys() == full_keys.keys() and live_keys
    for k in live_keys:
        np.testing.assert_allclose(live_keys[k], full_keys[k], atol=1e-6, err_msg=str(k))
    # what the viewport showed at the shown frame after the first edit: the rig as a full
    # re-simulation of that edit poses it (the second edit is later than the shown frame)
    world = _world_bones(scene, shown)
    for b in live_world:
        assert np.abs(live_world[b] - world[b]).max() <= 1e-5, b


def test_myoarm_live_finishes_a_shown_first_update_when_disabled_and_before_saving(empty_scene, tmp_path):
    import bpy

    scene = empty_scene
    rig, obj, act = _myoarm_scene(scene)
    simulate_scene.simulate_scene(scene)
    live.enable(scene)
    n = len(fcurves.find(fcurves.active_action(obj), ctl.path(ctl.synergy_prop(1)), id_data=obj).keyframe_points)
    scene.frame_set(int(_edit(obj, n // 3, 1.3)) + 2)
    live.update_now(scene, shown_first=True)
    assert not live.last_output().run.complete
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "live.blend"))
    assert live.last_output().run.complete  # saved with the whole clip
    scene.frame_set(int(_edit(obj, n // 2, 0.7)) + 2)
    live.update_now(scene, shown_first=True)
    assert not live.last_output().run.complete
    live.disable()
    keys = _pose_keys(scene)
    simulate_scene.simulate_scene(scene)
    full = _pose_keys(scene)
    for k in full:
        np.testing.assert_allclose(keys[k], full[k], atol=1e-6, err_msg=str(k))


def test_myoarm_live_at_24_fps_resumes_shows_the_frame_first_and_equals_a_full_simulation(empty_scene):
    """At 24 fps (MyoArm simulates at 100 Hz and interpolates back to the scene's frames) a live
    update resumes too, re-poses only the frames after the edit, stops at the shown frame, and
    the finished clip equals a full re-simulation."""
    from planted_controls import key_planted_controls
    from rigs import make_mixamo

    scene = empty_scene
    scene.render.fps, scene.render.fps_base = 24, 1.0
    n = 40
    scene.frame_start, scene.frame_end = 1, n
    rig = make_mixamo()
    W = np.array([[0.6, 0.1], [0.0, 0.3], [1.0, 0.0], [0.05, 0.4], [0.3, 0.0], [0.0, 0.3]])
    t = np.linspace(0, 1, n)
    C = np.stack([0.9 * np.clip(np.sin(np.pi * t) * 1.3, 0, 1), 0.2 + 0.2 * t])
    obj, act = key_planted_controls(W, C, np.arange(0, n - 1, 3).tolist() + [n - 1])
    scene.synergist.armature, scene.synergist.controls = rig, obj
    scene.synergist_sim.model = "myoarm"
    simulate_scene.simulate_scene(scene)
    live.enable(scene)
    try:
        first = live.last_output()
        assert first.q.shape[0] == n and first.run.states.shape[0] > 2 * n  # 100 Hz samples
        key_frame = _edit(obj, 7, 1.3)  # frame 22
        assert live.update_now(scene) is not None
        out = live.last_output()
        full = simulate_scene.compute(simulate_scene.gather(scene))
        assert out.run.resumed and 0 < out.keep < key_frame
        for seg in full.local:
            assert np.abs(out.local[seg] - full.local[seg]).max() <= 1e-9
        np.testing.assert_array_equal(out.q[:out.keep], first.q[:out.keep])
        scene.frame_set(int(_edit(obj, 5, 0.7)) + 2)  # frame 18: shown at 20
        assert live.update_now(scene, shown_first=True) is not None
        part = live.last_output()
        assert not part.run.complete
        full = simulate_scene.compute(simulate_scene.gather(scene))
        shown = scene.frame_current - scene.frame_start
        hi = int(np.searchsorted(np.arange(1, n + 1, dtype=float), np.arange(part.run.states.shape[0])[part.run.valid]
                                 * 0.24 + 1, side="right"))
        assert shown < hi < n
        for seg in full.local:
            assert np.abs(part.local[seg][:hi] - full.local[seg][:hi]).max() <= 1e-9
            np.testing.assert_array_equal(part.local[seg][hi:], out.local[seg][hi:])
        assert live.finish(scene) is not None
        done = live.last_output()
        for seg in full.local:
            assert np.abs(done.local[seg] - full.local[seg]).max() <= 1e-9
        assert np.abs(done.q - full.q).max() <= 1e-9 and done.r2 == full.r2
    finally:
        live.disable()
