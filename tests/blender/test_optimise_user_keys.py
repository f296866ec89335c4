"""Optimise starts from the animator's own keys, on any scene rate, and holds the last keyed pose
(issue 18, item 3, real bpy): the hand-placed c_i keys are the decision variables at their own
frames; Optimise's "before" is the Simulate just shown; a 360 fps scene optimises; after the
target's last key the arm holds the last keyed pose, judged by the evaluated rig's world-space
angle between the upper-arm and forearm bone directions over the whole clip."""

import bpy
import numpy as np
import pytest

from synergist.addon.bridge import fcurves
from synergist.addon.scene import armature, backups, controls as ctl, optimise as optimise_scene
from synergist.addon.scene import rig as demo_rig, simulate as simulate_scene
from synergist.analysis import metrics
from synergist.demo import data as demo_data
from synergist.demo import targets as demo_targets


def build(fps=100, key_every=5, keyed_until=1.0, perturb=0.8, c_keys=18, shared_frames=True):
    """The demo arm at ``fps``: the planted motion (100 Hz) baked onto the rig's target Action at
    every ``key_every``-th scene frame up to ``keyed_until`` of the clip and on its last frame; the controls keyed by hand
    (``keyframe_insert``: Blender's own automatic handles) at ``c_keys`` frames per curve (the
    same frames for both curves unless ``shared_frames`` is False), c_1 scaled by ``perturb``."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = fps
    W = demo_data.planted_W()
    C = demo_data.planted_C("7m", np.random.default_rng(1))
    q = demo_targets.target_angles(W, C)  # T x 3 rad at 100 Hz
    T = C.shape[1]
    n = int(np.floor((T - 1) / 100.0 * fps)) + 1
    frames = 1.0 + np.arange(n)
    t_f = (frames - 1.0) / fps * 100.0  # scene frames in 100 Hz samples
    rig = demo_rig.create_arm_rig("DemoArm", demo_data.segment_lengths())
    mocap = fcurves.new_action("T1 mocap")
    fcurves.assign(rig, mocap)
    m = int(np.ceil(keyed_until * n))
    keyed = np.union1d(np.arange(0, m, key_every), [m - 1])  # the last frame of the keyed part keyed too
    q_f = np.column_stack([np.interp(t_f[keyed], np.arange(T), q[:, j]) for j in range(3)])
    armature.bake_angles(armature.bone_map(rig), mocap, frames[keyed], q_f)
    scene.synergist.armature = rig
    obj = ctl.ensure_controls(bpy.context, "Demo", demo_data.MUSCLES, W.shape[1], W)
    act = ctl.trial_action(obj, "T1", "7m")
    fcurves.assign(obj, act)
    for i in range(C.shape[0]):
        for j, m in enumerate(demo_data.MUSCLES):
            ctl.set_weight_keys(obj, act, m, i + 1, [1.0], [W[j, i]])
    for i in range(C.shape[0]):
        at = np.unique(np.rint(np.linspace(0, n - 1, c_keys + (0 if shared_frames else 3 * i)))).astype(int)
        for f in at:  # the animator's keys: Blender's default (automatic clamped) handles
            obj[ctl.synergy_prop(i + 1)] = float(np.interp(t_f[f], np.arange(T), C[i])) * (perturb if i == 0 else 1.0)
            obj.keyframe_insert(data_path=ctl.path(ctl.synergy_prop(i + 1)), frame=float(frames[f]))
    scene.frame_start, scene.frame_end = 1, n
    return scene, rig, obj, act, frames[keyed]


def _keys(obj, act):
    return [fcurves.read_keys(fcurves.find(act, ctl.path(ctl.synergy_prop(i)), id_data=obj)) for i in (1, 2)]


def _simulate_then_optimise(scene, max_iter=4):
    s = scene.synergist_sim
    simulate_scene.simulate_scene(scene)
    shown = list(s.r2)
    inp = optimise_scene.gather(scene)
    res = optimise_scene.compute(inp, max_iter=max_iter)
    optimise_scene.apply(scene, inp, res, undo=False)
    return inp, res, shown


def test_optimise_starts_from_the_hand_placed_keys_and_its_before_is_the_simulate_shown():
    scene, rig, obj, act, keyed = build()
    user = _keys(obj, act)
    assert sum(f.size for f, _ in user) == 36
    inp = optimise_scene.gather(scene)
    assert inp.note == ""  # the keys as they are: no re-keying
    for i, (f, v) in enumerate(user):
        np.testing.assert_allclose(inp.key_frames[i], f - 1.0)  # 100 fps: sample = frame - 1
        np.testing.assert_allclose(inp.key_values[i], v)
    inp, res, shown = _simulate_then_optimise(scene)
    s = scene.synergist_sim
    print("simulate", shown, "optimise before", list(s.opt_r2_before), "after", list(s.opt_r2_after),
          "re-simulated", list(s.r2))
    assert list(s.opt_r2_before) == shown  # the same float64 numbers, stored as float32
    assert list(s.opt_r2_after) == pytest.approx(list(s.r2), abs=1e-3)  # Blender's rewritten curves, re-simulated
    assert s.opt_r2_after[1] > s.opt_r2_before[1] and s.opt_note == ""
    # the backup holds the user's keys exactly
    (backup,) = backups.backups(act.name)
    for (f0, v0), (f1, v1) in zip(user, _keys(obj, backup)):
        np.testing.assert_array_equal(f0, f1)
        np.testing.assert_array_equal(v0, v1)


def test_curves_keyed_at_different_frames_are_rekeyed_with_a_note_and_the_backup_keeps_them():
    scene, rig, obj, act, keyed = build(shared_frames=False)
    user = _keys(obj, act)
    assert user[0][0].size != user[1][0].size
    inp, res, shown = _simulate_then_optimise(scene, max_iter=2)
    s = scene.synergist_sim
    assert "union" in s.opt_note and "backup" in s.opt_note and "\n" not in s.opt_note
    assert list(s.opt_r2_before) == shown
    (backup,) = backups.backups(act.name)
    for (f0, v0), (f1, v1) in zip(user, _keys(obj, backup)):
        np.testing.assert_array_equal(f0, f1)
        np.testing.assert_array_equal(v0, v1)


def test_optimise_runs_on_a_360_fps_scene():
    """360 fps is no whole fraction of the 1 kHz physics rate: the simulation runs at 100 Hz, 3.6
    scene frames a sample; the targets land on the nearest samples (the last key included)."""
    scene, rig, obj, act, keyed = build(fps=360, key_every=7)
    inp, res, shown = _simulate_then_optimise(scene)
    s = scene.synergist_sim
    assert inp.sim.rate_hz == 100.0 and inp.frames_per_sample == pytest.approx(3.6)
    n_samples = inp.sim.C.shape[1]
    # the last keyed frame (717: 199.2 samples) rounds past the last sample (198): the old failure
    assert keyed[-1] == scene.frame_end == 717 and np.rint((keyed[-1] - 1) / 3.6) == n_samples
    assert inp.target_idx.max() == n_samples - 1
    print("360 fps: simulate", shown, "optimise", list(s.opt_r2_before), "->", list(s.opt_r2_after))
    assert list(s.opt_r2_before) == shown
    assert s.opt_r2_after[1] > s.opt_r2_before[1]


def _world_elbow_deg(scene, rig, action, frames):
    """Angle (deg) between the upper-arm and forearm bone directions of the evaluated rig (world
    space) at ``frames``, with ``action`` shown."""
    saved = fcurves.active_action(rig)
    fcurves.assign(rig, action)
    up, fore = armature.bone_map(rig).bones[:2]
    out = []
    try:
        for f in frames:
            scene.frame_set(int(f))
            ev = rig.evaluated_get(bpy.context.evaluated_depsgraph_get())
            d = [np.asarray((ev.matrix_world @ ev.pose.bones[b].matrix).to_3x3().col[1]) for b in (up, fore)]
            d = [v / np.linalg.norm(v) for v in d]
            out.append(np.degrees(np.arccos(np.clip(d[0] @ d[1], -1.0, 1.0))))
    finally:
        fcurves.assign(rig, saved)
    return np.asarray(out)


def test_after_the_last_key_the_arm_holds_the_last_keyed_pose():
    """The target is keyed over the first 60 % of the clip only; an animator sees it hold the last
    keyed pose after that, and so should the optimised arm (world-space elbow angle of the evaluated
    rig against the target's over the whole clip, before and after Optimise)."""
    scene, rig, obj, act, keyed = build(keyed_until=0.6, perturb=0.7)
    frames = simulate_scene.scene_frames(scene)
    target = bpy.data.actions["T1 mocap"]
    want = _world_elbow_deg(scene, rig, target, frames)
    simulate_scene.simulate_scene(scene)
    sim = scene.synergist_sim.sim_action
    got0 = _world_elbow_deg(scene, rig, sim, frames)
    _simulate_then_optimise(scene, max_iter=6)
    got1 = _world_elbow_deg(scene, rig, scene.synergist_sim.sim_action, frames)
    tail = frames > keyed[-1]
    r2_0, r2_1 = metrics.r2(got0, want), metrics.r2(got1, want)
    err_tail = np.abs(got1 - want)[tail].max()
    print(f"world elbow r2 {r2_0:.3f} -> {r2_1:.3f}; after the last key max error {np.abs(got0 - want)[tail].max():.1f}"
          f" -> {err_tail:.1f} deg")
    assert r2_1 > max(r2_0, 0.9)
    assert err_tail < 5.0
