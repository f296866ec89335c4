"""Extraction into the controls object, coefficient and weight curves, activations (real bpy)."""

import bpy
import numpy as np
import pytest

from synergist.addon.scene import controls, extract as extract_scene
from synergist.addon.bridge import fcurves
from synergist.addon import jobs
from synergist.demo import data as demo_data

TOL = 0.01  # default key tolerance, fraction of full scale


def trial_frames(obj, action, scene):
    C, rate, f0 = controls.get_dense(action)
    return controls.sample_frames(rate, C.shape[1], scene, f0)


def test_one_action_per_trial_matching_core_C(extracted, demo_dataset):
    obj, result = extracted
    scene = bpy.context.scene
    n = result["n"]
    assert obj.name == "Demo Synergist" and controls.n_of(obj) == n == 2
    actions = controls.trial_actions(obj)
    assert len(actions) == len(demo_dataset["trials"]) == 18
    by_trial = {a[controls.TRIAL_KEY]["trial"]: a for a in actions}
    for tr in result["trials"]:
        action = by_trial[tr["trial"]]
        assert tr["condition"] in action.name and tr["trial"] in action.name
        frames = trial_frames(obj, action, scene)
        for i in range(n):
            fc = fcurves.find(action, f'["synergy_{i + 1}"]', id_data=obj)
            assert fc is not None
            keys = len(fc.keyframe_points)
            assert 5 <= keys <= 60, f"{action.name} synergy_{i + 1}: {keys} keys for a 2 s throw"
            err = np.abs(fcurves.evaluate(fc, frames) - tr["C"][i]).max()
            assert err <= TOL + 1e-4, f"{action.name} synergy_{i + 1}: error {err:.4f} > {TOL}"
    # The curves' scaling keeps A = W C of the core: W_scaled C_scaled == W_unit C_core.
    Cs = np.concatenate([tr["C"] for tr in result["trials"]], axis=1)
    np.testing.assert_allclose(result["W"] @ Cs, result["W_unit"] @ result["C_core"], atol=1e-9)
    assert Cs.max() == pytest.approx(1.0) and Cs.min() >= 0.0
    # The planted synergies are found (cosine of best-matching columns).
    Wp = demo_data.planted_W()
    Wu = np.asarray(result["W_unit"])
    cos = np.abs(Wu.T @ Wp)
    assert min(cos.max(axis=0)) > 0.95, cos


def test_synergy_key_edit_moves_activations(extracted):
    obj, result = extracted
    scene = bpy.context.scene
    action = fcurves.active_action(obj)
    fc = fcurves.find(action, '["synergy_1"]', id_data=obj)
    # The key nearest to the peak of c1.
    frames, values = fcurves.read_keys(fc)
    k = int(np.argmax(values))
    f = float(frames[k])
    muscles = controls.muscles_of(obj)
    scene.frame_set(int(f))
    before = np.array([obj[controls.activation_prop(m)] for m in muscles])
    _, W, C = controls.sample_synergies(obj, [f])
    np.testing.assert_allclose(before, W[0] @ C[:, 0], atol=1e-5)
    kp = fc.keyframe_points[k]
    kp.co.y -= 0.3
    kp.handle_left.y -= 0.3
    kp.handle_right.y -= 0.3
    fc.update()
    bpy.context.view_layer.update()  # what Blender's event loop does after an edit
    scene.frame_set(int(f))
    after = np.array([obj[controls.activation_prop(m)] for m in muscles])
    expected = before - 0.3 * W[0][:, 0]
    np.testing.assert_allclose(after, expected, atol=1e-4)
    # The locked activation view in the Action followed the edit with no button.
    j = int(np.argmax(W[0][:, 0]))
    view = fcurves.find(action, f'["activation_{muscles[j]}"]', id_data=obj)
    assert view.lock
    assert fcurves.evaluate(view, [f])[0] == pytest.approx(expected[j], abs=1e-4)
    assert controls.is_edited(obj, action)


def test_weight_curve_edit_and_time_varying_W(extracted):
    obj, result = extracted
    scene = bpy.context.scene
    action = fcurves.active_action(obj)
    muscles = controls.muscles_of(obj)
    frames = trial_frames(obj, action, scene)
    f = float(frames[115])
    scene.frame_set(int(f))
    a0 = obj[controls.activation_prop("DeltA")]
    c = controls.sample_synergies(obj, [f])[2][:, 0]
    fc = fcurves.find(action, '["weight_DeltA_1"]', id_data=obj)
    assert len(fc.keyframe_points) == 1  # constant by default
    w_old = fc.keyframe_points[0].co.y
    fc.keyframe_points[0].co.y = w_old + 0.2
    fc.update()
    scene.frame_set(int(f))
    assert obj[controls.activation_prop("DeltA")] == pytest.approx(a0 + 0.2 * c[0], abs=1e-4)
    assert obj[controls.activation_prop("Bic")] == pytest.approx(
        float(controls.sample_synergies(obj, [f])[1][0, muscles.index("Bic")] @ c), abs=1e-4)
    # Key the weight over time: W(t) differs between frames and sample_synergies follows it.
    controls.set_weight_keys(obj, action, "DeltA", 1, [frames[0], frames[-1]], [0.0, 1.0])
    _, Wt, _ = controls.sample_synergies(obj, [frames[0], frames[-1]])
    assert Wt[0, 0, 0] == pytest.approx(0.0, abs=1e-6) and Wt[1, 0, 0] == pytest.approx(1.0, abs=1e-6)
    scene.frame_set(int(f))
    w_mid = controls.sample_synergies(obj, [f])[1][0, 0, 0]
    assert 0.0 < w_mid < 1.0
    assert obj[controls.activation_prop("DeltA")] == pytest.approx(
        float(controls.sample_synergies(obj, [f])[1][0, 0] @ c), abs=1e-4)


def test_reextraction_keeps_edited_actions(extracted):
    obj, result = extracted
    actions = controls.trial_actions(obj)
    edited = actions[0]
    fc = fcurves.find(edited, '["synergy_1"]', id_data=obj)
    fc.keyframe_points[1].co.y += 0.1
    fc.update()
    snapshot = fcurves.read_keys(fc)
    names_before = {a.name for a in bpy.data.actions}
    extract_scene.apply(bpy.context, result)
    from synergist.addon.scene import backups
    new = {a.name for a in bpy.data.actions if not backups.is_backup(a)} - names_before
    assert len(backups.backups()) == len(actions) - 1  # the 17 unedited ones were stashed, then re-keyed
    assert len(new) == 1, new  # only the edited trial got a new Action
    (new_name,) = new
    assert new_name.startswith(edited.name)
    # The user's edit is untouched.
    np.testing.assert_array_equal(fcurves.read_keys(fc)[1], snapshot[1])
    assert controls.get_result(obj)["kept_edited"] == [edited.name]


def test_reduce_keys_operator_other_tolerance(extracted):
    obj, result = extracted
    scene = bpy.context.scene
    action = fcurves.active_action(obj)
    n_before = len(fcurves.find(action, '["synergy_1"]', id_data=obj).keyframe_points)
    scene.synergist.key_tolerance = 0.002
    assert bpy.ops.synergist.reduce_keys() == {"FINISHED"}
    fc = fcurves.find(action, '["synergy_1"]', id_data=obj)
    assert len(fc.keyframe_points) > n_before
    C = controls.get_dense(action)[0]
    frames = trial_frames(obj, action, scene)
    assert np.abs(fcurves.evaluate(fc, frames) - C[0]).max() <= 0.002 + 1e-4


def test_extract_operator_headless_and_errors(empty_scene, demo_dataset):
    from pathlib import Path

    from synergist.addon.scene import recordings as channel_ui

    with pytest.raises(RuntimeError, match="No recordings"):  # the operator's poll says why
        bpy.ops.synergist.extract()
    files = sorted(str(Path(demo_dataset["dir"]) / t["file"]) for t in demo_dataset["trials"])[:6]
    channel_ui.add_recordings(bpy.context, files)
    s = empty_scene.synergist
    s.n_mode, s.n_fixed, s.restarts, s.character = "FIXED", 2, 1, "Op"
    s.channels[0].muscle = ""
    with pytest.raises(RuntimeError, match="channel 'DeltA'"):
        bpy.ops.synergist.extract()
    s.channels[0].muscle = "DeltA"
    assert bpy.ops.synergist.extract() == {"FINISHED"}
    obj = bpy.data.objects["Op Synergist"]
    assert controls.n_of(obj) == 2 and len(controls.trial_actions(obj)) == 6


def _demo_files(demo_dataset, k):
    from pathlib import Path

    return sorted(str(Path(demo_dataset["dir"]) / t["file"]) for t in demo_dataset["trials"])[:k]


def test_job_progress_cancel_and_result(empty_scene, demo_dataset):
    """The Job itself (the operators' worker): Esc before the first report, and a full run."""
    from synergist.addon.scene import recordings as channel_ui

    channel_ui.add_recordings(bpy.context, _demo_files(demo_dataset, 6))
    s = empty_scene.synergist
    s.n_mode, s.n_fixed, s.restarts = "FIXED", 2, 1
    spec = extract_scene.build_spec(bpy.context)
    # A job cancelled before its first progress report ends with Cancelled and no result.
    early = jobs.Job(lambda p: extract_scene.compute(spec, p))
    early.cancel()
    with pytest.raises(jobs.Cancelled):
        early.run_sync()
    assert early.result is None and isinstance(early.error, jobs.Cancelled)
    # Run to the end in the worker thread: progress reaches 1, the result is plain data.
    job = jobs.Job(lambda p: extract_scene.compute(spec, p)).start()
    assert job.join(60)
    assert job.error is None and job.status()[0] == 1.0 and job.result["n"] == 2
    assert controls.find_controls(bpy.context) is None  # nothing applied by the worker


def test_curve_operators_trial_weights(extracted):
    obj, result = extracted
    scene = bpy.context.scene
    actions = controls.trial_actions(obj)
    target = actions[5]
    assert bpy.ops.synergist.select_trial(action=target.name) == {"FINISHED"}
    assert fcurves.active_action(obj) == target
    assert (scene.frame_start, scene.frame_end) == (1, 200)
    # Key all weights at two frames with different values: W(t) varies between them.
    scene.frame_set(50)
    assert bpy.ops.synergist.key_weights() == {"FINISHED"}
    fc = fcurves.find(target, '["weight_WrstE_2"]', id_data=obj)
    scene.frame_set(150)
    assert bpy.ops.synergist.key_weights() == {"FINISHED"}
    fc.keyframe_points[-1].co.y = 0.0
    fc.update()
    _, W, _ = controls.sample_synergies(obj, [50.0, 150.0])
    j = controls.muscles_of(obj).index("WrstE")
    assert W[0, j, 1] == pytest.approx(result["W"][j][1], abs=1e-6) and W[0, j, 1] > 0.0
    assert W[1, j, 1] == 0.0
    assert bpy.ops.synergist.bake_activations() == {"FINISHED"}
    # Back to constant weights at the extracted W.
    assert bpy.ops.synergist.reset_weights() == {"FINISHED"}
    assert len(fc.keyframe_points) == 1
    _, W, _ = controls.sample_synergies(obj, [50.0, 150.0])
    np.testing.assert_allclose(W[0], np.asarray(result["W"]), atol=1e-6)
    np.testing.assert_allclose(W[1], np.asarray(result["W"]), atol=1e-6)


def test_cancel_reaches_inside_the_nmf_sweep(empty_scene, demo_dataset):
    """Esc during the sweep stops it after the current order N, not after the whole sweep."""
    from synergist.addon.scene import recordings as channel_ui

    channel_ui.add_recordings(bpy.context, _demo_files(demo_dataset, 3))
    s = empty_scene.synergist
    s.n_mode, s.restarts = "AUTO", 2
    spec = extract_scene.build_spec(bpy.context)
    seen = []
    progress = jobs.Progress()

    def report(fraction, message=""):
        seen.append(message)
        if message.startswith("NMF: N = 2"):
            progress.cancel()

    progress.report = report
    with pytest.raises(jobs.Cancelled):
        extract_scene.compute(spec, progress)
    nmf_steps = [m for m in seen if m.startswith("NMF")]
    assert nmf_steps[-1].startswith("NMF: N = 2") and len(nmf_steps) == 2
    assert controls.find_controls(bpy.context) is None
