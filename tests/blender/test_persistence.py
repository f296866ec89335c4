"""Save and reopen keep the curves, weights, settings, recordings and pictures (real bpy)."""

import json

import bpy
import numpy as np

from synergist.addon.scene import controls
from synergist.addon.bridge import fcurves


def _curves(obj):
    out = {}
    for action in controls.trial_actions(obj):
        for fc in fcurves.all_fcurves(action, obj):
            if fc.data_path.startswith('["activation_'):
                continue  # the baked view: re-baked after the edits, checked below
            f, v = fcurves.read_keys(fc)
            out[(action.name, fc.data_path)] = np.concatenate([f, v])
    return out


def test_save_and_reopen(extracted, tmp_path):
    obj, result = extracted
    s = bpy.context.scene.synergist
    # User changes: a setting, a weight key, a coefficient key.
    s.lowpass_hz, s.key_tolerance, s.n_rule = 8.0, 0.02, "VAF"
    action = fcurves.active_action(obj)
    fcurves.find(action, '["weight_Bic_2"]', id_data=obj).keyframe_points[0].co.y = 0.42
    fcurves.find(action, '["synergy_2"]', id_data=obj).keyframe_points[2].co.y = 0.33
    before = _curves(obj)
    summary = controls.get_result(obj)
    dense = {a.name: controls.get_dense(a)[0] for a in controls.trial_actions(obj)}
    path = tmp_path / "saved.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert controls.find_controls(bpy.context) is None
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    obj = controls.find_controls(bpy.context)
    s = bpy.context.scene.synergist
    assert (s.lowpass_hz, s.key_tolerance, s.n_rule) == (8.0, np.float32(0.02), "VAF")
    assert len(s.recordings) == 18 and {c.muscle for c in s.channels} == set(result["muscles"])
    after = _curves(obj)
    assert after.keys() == before.keys()
    for k in before:
        np.testing.assert_array_equal(after[k], before[k])
    action = fcurves.active_action(obj)
    assert fcurves.find(action, '["weight_Bic_2"]', id_data=obj).keyframe_points[0].co.y == np.float32(0.42)
    assert controls.get_result(obj) == summary
    assert [r["file"] for r in json.loads(obj.synergist.recordings)] == [r["file"] for r in summary["recordings"]]
    for a in controls.trial_actions(obj):
        np.testing.assert_array_equal(controls.get_dense(a)[0], dense[a.name])
    assert controls.is_edited(obj, action)  # the edit is still recognised as the user's
    # Drivers still compute the activations after reopening.
    scene = bpy.context.scene
    scene.frame_set(100)
    _, A = controls.activations(obj, [100.0])
    got = [obj[controls.activation_prop(m)] for m in controls.muscles_of(obj)]
    np.testing.assert_allclose(got, A[:, 0], atol=1e-5)
    controls.bake_activation_view(obj, action)  # a no-op unless the keys changed since the last bake
    view = fcurves.find(action, '["activation_Bic"]', id_data=obj)
    assert view.lock and fcurves.evaluate(view, [100.0])[0] == np.float32(A[2, 0])
    for name in ("Synergist r2 VAF", "Synergist W"):
        img = bpy.data.images[name]
        assert img.packed_file is not None and img.size[0] > 100


def test_demo_blend_contains_the_scene(demo_dataset, tmp_path, registered):
    """The demo's scene and synergies stages (the operators' code) saved and reopened."""
    from synergist.demo import scene as demo_scene
    from synergist.demo import pipeline as demo

    ctx = demo.DemoContext(tmp_path, seed=0, quiet=True)
    ctx.data["truth"], ctx.data["dataset"] = demo_dataset, demo_dataset["dir"]
    (tmp_path / "data").mkdir()
    demo_scene.stage_scene(ctx)
    demo_scene.stage_synergies(ctx)
    demo.stage_save(ctx)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "demo.blend"), load_ui=False)
    rep = ctx.report
    obj = controls.find_controls(bpy.context)
    assert obj.name == "Demo Synergist" and controls.n_of(obj) == rep["synergies"]["n"] == 2
    assert len(controls.trial_actions(obj)) == 18
    assert rep["synergies"]["key_fit_max_error"] <= 0.01 + 1e-4
    assert 5 <= rep["synergies"]["keys_per_curve_median"] <= 60
    assert min(rep["synergies"]["planted_w_cosine"]) > 0.95
    assert len(obj.animation_data.drivers) == 6  # activation_<muscle>
    s = bpy.context.scene.synergist
    assert len(s.recordings) == 18 and s.armature.name == "DemoArm"
    assert all(f"{t['name']} mocap" in bpy.data.actions for t in demo_dataset["trials"])
    assert all(f"{t['name']} markers" in bpy.data.collections for t in demo_dataset["trials"])
    assert rep["scene"]["marker_arm_elbow_rms_rad"] < 1e-3  # planar demo markers: exact
    assert rep["scene"]["marker_arm_action"] in bpy.data.actions
    assert bpy.data.objects[rep["scene"]["bvh_rig"]].type == "ARMATURE"
    assert rep["scene"]["real_arm_action"] in bpy.data.actions  # the real upper-limb C3D, baked
    assert bpy.data.images["Synergist W"].packed_file is not None
