"""Coefficient optimisation from the Blender scene (real bpy): sparse keyed targets, the curves
rewritten to reproduce the optimiser's keys, backup Action, undo, cancel, stepwise method."""

import threading

import bpy
import numpy as np
import pytest

from synergist.addon.scene import armature, controls as ctl, rig as demo_rig, optimise as optimise_scene, simulate as simulate_scene
from synergist.addon.bridge import fcurves
from synergist.addon import jobs
from synergist.demo import data as demo_data
from synergist.demo import targets as demo_targets
from synergist.sim.keys import curve_from_keys, reduce_keys
from ui_driver import compute_stops_when_cancelled

from planted_controls import key_planted_controls

TARGET_STEP = 5  # the target Action keys every 5th frame only


def build_scene(perturb=0.75):
    """Demo arm whose target (planted motion) is keyed every TARGET_STEP frames; controls keyed
    with the planted W and reduced planted C, c1 scaled by ``perturb``."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = 100
    W = demo_data.planted_W()
    C = demo_data.planted_C("7m", np.random.default_rng(1))
    q = demo_targets.target_angles(W, C)
    T = C.shape[1]
    rig = demo_rig.create_arm_rig("DemoArm", demo_data.segment_lengths())
    mocap = fcurves.new_action("T1 mocap")
    fcurves.assign(rig, mocap)
    bmap = armature.bone_map(rig)
    keyed = np.arange(0, T, TARGET_STEP)
    armature.bake_angles(bmap, mocap, 1.0 + keyed, q[keyed])
    scene.synergist.armature = rig
    idx = reduce_keys(1.0 + np.arange(T), C, 0.01)  # one key set shared by both curves
    C_start = C.copy()
    C_start[0] *= perturb
    obj, act = key_planted_controls(W, C_start, idx)
    scene.frame_start, scene.frame_end = 1, T
    return scene, rig, obj, act, keyed


def curves_snapshot(obj, action_name):
    """Keys and handles of the synergy and weight curves (the activation curves are baked by
    the controls' own handler)."""
    action = bpy.data.actions[action_name]
    out = {}
    for fc in fcurves.all_fcurves(action, obj):
        if not fc.data_path.startswith(('["synergy_', '["weight_')):
            continue
        kp = fc.keyframe_points
        buf = np.empty(6 * len(kp), dtype=np.float32)
        co, hl, hr = (np.empty(2 * len(kp), dtype=np.float32) for _ in range(3))
        kp.foreach_get("co", co)
        kp.foreach_get("handle_left", hl)
        kp.foreach_get("handle_right", hr)
        buf[:] = np.concatenate([co, hl, hr])
        out[(fc.data_path, fc.array_index)] = buf
    return out


def assert_same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=str(k))


def test_targets_are_the_keyed_frames_only():
    scene, rig, obj, act, keyed = build_scene()
    inp = optimise_scene.gather(scene)
    np.testing.assert_array_equal(inp.target_idx, keyed)
    assert inp.method == "KEYFRAMES" and inp.dofs == ("shoulder", "elbow", "wrist")
    assert inp.key_values.shape[0] == 2 and inp.key_frames.shape == inp.key_values.shape


def test_keyframe_optimisation_improves_fit_and_writes_reproducible_keys():
    scene, rig, obj, act, keyed = build_scene()
    before = curves_snapshot(obj, act.name)
    backup, res = optimise_scene.optimise_scene(scene, max_iter=8)
    assert not res.cancelled
    print("r2 before", res.r2_before, "after", res.r2_after, f"{res.seconds:.2f} s")
    assert min(res.r2_after.values()) > 0.98 and res.r2_after["shoulder"] > res.r2_before["shoulder"]
    # The previous curves live on in a backup Action of the trial Action, unchanged.
    from synergist.addon.scene import backups
    assert backups.info(backup)["of"] == act.name and backup.use_fake_user
    assert_same(before, curves_snapshot(obj, backup.name))
    # Blender evaluates the rewritten c_i F-curves as the optimiser's key curves (PCHIP).
    frames = simulate_scene.scene_frames(scene)
    _, _, C_blender = ctl.sample_synergies(obj, frames)
    C_opt = np.vstack([curve_from_keys(res.key_frames[i], res.key_values[i], frames - 1) for i in range(2)])
    np.testing.assert_allclose(C_blender, C_opt, atol=2e-4)
    # The result is re-simulated and baked; the panel's numbers and picture are there.
    s = scene.synergist_sim
    assert s.opt_has_result and s.opt_r2_after[0] == pytest.approx(res.r2_after["shoulder"])
    assert s.sim_action is not None and fcurves.active_action(rig) == s.sim_action
    assert bpy.data.images.get(s.opt_image) is not None
    # ed.undo (works in background bpy) brings the previous curves back.
    obj_name, act_name = obj.name, act.name
    assert bpy.ops.ed.undo() == {"FINISHED"}
    assert_same(before, curves_snapshot(bpy.data.objects[obj_name], act_name))


def test_backup_restore_path_restores_previous_curves():
    scene, rig, obj, act, keyed = build_scene()
    before = curves_snapshot(obj, act.name)
    optimise_scene.apply(scene, *_optimised(scene), undo=False)
    with pytest.raises(AssertionError):
        assert_same(before, curves_snapshot(obj, act.name))
    assert bpy.ops.synergist.restore_backup() == {"FINISHED"}
    assert_same(before, curves_snapshot(obj, act.name))


def _optimised(scene):
    inp = optimise_scene.gather(scene)
    return inp, optimise_scene.compute(inp, max_iter=2)


def test_cancelled_optimisation_leaves_curves_untouched():
    scene, rig, obj, act, keyed = build_scene()
    before = curves_snapshot(obj, act.name)
    names = {a.name for a in bpy.data.actions}
    inp = optimise_scene.gather(scene)
    # Cancelled inside the optimiser: errors.Cancelled, no result to apply.
    compute_stops_when_cancelled(optimise_scene.compute, inp)
    # The background Job path: start, press Esc; the job ends Cancelled with no result.
    gate = threading.Event()

    def fn(progress):
        gate.wait(5.0)
        return optimise_scene.compute(inp, progress, max_iter=3)

    job = jobs.Job(fn, "Optimise").start()
    job.cancel()
    gate.set()
    assert job.join(10.0)
    assert isinstance(job.error, jobs.Cancelled) and job.result is None
    assert {a.name for a in bpy.data.actions} == names
    assert_same(before, curves_snapshot(obj, act.name))
    assert not scene.synergist_sim.opt_has_result


def test_stepwise_method_writes_its_filtered_curves_as_keys():
    """The thesis's per-step method: the filtered dense C is reduced to keys within the scene's
    key tolerance. (Its fit quality is the optimiser's business: sim/thesis/stepwise.py.)"""
    scene, rig, obj, act, keyed = build_scene(perturb=0.85)
    s = scene.synergist_sim
    s.opt_dofs = (True, True, False)  # match shoulder and elbow only
    backup, res = optimise_scene.optimise_scene(scene, method="STEPWISE")
    assert backup is not None and not res.cancelled
    _, _, C_blender = ctl.sample_synergies(obj, simulate_scene.scene_frames(scene))
    tol = scene.synergist.key_tolerance
    assert np.abs(C_blender - res.C).max() <= tol + 1e-3
    assert np.isnan(s.opt_r2_after[2])  # the wrist did not count
    assert s.opt_r2_after[0] == pytest.approx(res.r2_after["shoulder"])


def test_optimise_operator_runs_headless():
    scene, rig, obj, act, keyed = build_scene(perturb=0.9)
    s = scene.synergist_sim
    s.opt_max_iter = 6
    assert bpy.ops.synergist.optimise() == {"FINISHED"}
    from synergist.addon.scene import backups
    assert s.opt_has_result and len(backups.backups(act.name)) == 1
    # Simulate's score (every frame against the target Action, interpolated between its keys every
    # 5th frame), which the optimiser's own (at the keyed frames: r^2 1.0) bounds from above
    assert min(s.opt_r2_after) > max(0.98, min(s.opt_r2_before)), (tuple(s.opt_r2_before), tuple(s.opt_r2_after))


def test_optimisation_panel_shows_r2_and_picture():
    from layout_recorder import draw_panel
    from synergist.panels.optimisation_panel import SYNERGIST_PT_optimisation

    scene, rig, obj, act, keyed = build_scene()
    rec = draw_panel(SYNERGIST_PT_optimisation)
    assert not [c for c in rec.calls if c[0] == "template_icon"]
    assert {"synergist.optimise", "synergist.restore_backup"} <= set(rec.names("operator"))
    optimise_scene.optimise_scene(scene, max_iter=2)
    rec = draw_panel(SYNERGIST_PT_optimisation)
    icons = [c for c in rec.calls if c[0] == "template_icon"]
    assert len(icons) == 1  # (its icon id is 0 in background bpy: no preview renderer)
    img = bpy.data.images[scene.synergist_sim.opt_image]
    assert img.size[0] > 100 and img.size[1] > 100
    labels = [c[2].get("text", "") for c in rec.calls if c[0] == "label"]
    assert any(t.startswith("shoulder") for t in labels)
