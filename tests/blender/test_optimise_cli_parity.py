"""Blender's Optimise operator and ``synergist optimise --blend`` run the same computation
(issue 11, item 6): on the same saved scene they give the same r^2 per DoF and the same keys,
with the scene's Optimisation settings (shared defaults: defaults.py) and the keyed frames of
the target Action as the targets (real bpy)."""

import json

import bpy
import numpy as np
import pytest

from synergist import cli, defaults
from synergist.addon.bridge import fcurves
from synergist.addon.scene import controls as ctl
from synergist.sim.thesis.description import DOFS

from test_optimise_blender import build_scene


def test_blender_properties_default_to_the_shared_defaults():
    props = bpy.types.Scene.bl_rna.properties["synergist_sim"].fixed_type.properties
    O = defaults.OPTIMISE
    assert props["opt_key_step"].default == 0  # the panel optimises the user's own keys (--key-step: a grid)
    assert props["opt_max_iter"].default == O["max_iter"]
    assert props["opt_reg_orig"].default == pytest.approx(O["reg_orig"])
    assert props["opt_reg_effort"].default == pytest.approx(O["reg_effort"])
    assert tuple(props["opt_weights"].default_array) == pytest.approx(O["weights"])
    # What the Optimise button gathers from a fresh scene equals the command line's defaults exactly
    # (Blender keeps float properties as float32: 0.01 is read back as typed).
    from synergist.addon.scene import optimise as optimise_scene
    from synergist.sim.thesis.optimise import OptimiseSettings

    scene = build_scene()[0]
    st = optimise_scene.opt_settings(optimise_scene.gather(scene))
    cli_default = OptimiseSettings(weights=O["weights"], threads=st.threads)
    assert (st.reg_orig, st.reg_effort, st.max_iter, st.weights, st.seed) == (
        cli_default.reg_orig, cli_default.reg_effort, cli_default.max_iter, cli_default.weights, cli_default.seed)
    assert st.reg_orig == O["reg_orig"] and optimise_scene.gather(scene).key_step == 0


def _keys(obj, action, n):
    out = []
    for i in range(1, n + 1):
        frames, values = fcurves.read_keys(fcurves.find(action, ctl.path(ctl.synergy_prop(i)), id_data=obj))
        out.append((np.asarray(frames, float), np.asarray(values, float)))
    return out


def test_operator_and_cli_blend_give_the_same_result(tmp_path, capsys):
    scene, rig, obj, act, keyed = build_scene(perturb=0.8)
    s = scene.synergist_sim
    # Non-default settings saved in the file: the CLI must take the scene's, as the button does.
    s.opt_key_step, s.opt_max_iter, s.opt_reg_orig, s.opt_reg_effort = 8, 5, 0.02, 2e-4
    path = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)

    assert bpy.ops.synergist.optimise() == {"FINISHED"}  # gather -> compute -> apply
    r2_blender = dict(zip(DOFS, s.opt_r2_after))
    r2_before_blender = dict(zip(DOFS, s.opt_r2_before))
    keys_blender = _keys(obj, act, 2)
    assert min(r2_blender.values()) > min(r2_before_blender.values())  # it did optimise

    out = tmp_path / "opt.json"
    assert cli.main(["optimise", "--blend", str(path), "--out", str(out)]) == 0
    rep = json.loads(out.read_text())
    kf = rep["keyframes"]
    # The same targets (only the keyed frames) and the same settings (the scene's).
    assert rep["n_targets"] == keyed.size and rep["target_action"] == "T1 mocap"
    assert sum(v is not None for v in rep["trajectories"]["elbow_target_deg"]) == keyed.size
    assert rep["settings"]["key_step"] == 8 and rep["settings"]["max_iter"] == 5
    assert rep["settings"]["reg_orig"] == pytest.approx(0.02) and rep["settings"]["reg_effort"] == pytest.approx(2e-4)
    assert kf["iterations"] >= 1
    # The same result: r^2 per DoF (float32 panel properties) and the keys Blender wrote.
    for d in DOFS:
        assert kf["r2_before"][d] == pytest.approx(r2_before_blender[d], abs=1e-6), d
        assert kf["r2_after"][d] == pytest.approx(r2_blender[d], abs=1e-6), d
    T = rep["n_frames"]
    frames_cli = np.asarray(kf["key_frames"], float)
    assert frames_cli[0] == 0 and frames_cli[-1] == T - 1 and np.all(np.diff(frames_cli)[:-1] == 8)
    values_cli = np.asarray(kf["key_values"], float)
    assert values_cli.min() >= 0.0  # (within the controls' ranges 0..c_max_i: written as they are)
    for i, (frames, values) in enumerate(keys_blender):
        np.testing.assert_allclose(frames, 1.0 + frames_cli, atol=1e-6)  # scene frame = 1 + sample
        np.testing.assert_allclose(values, values_cli[i], atol=1e-6)
    printed = capsys.readouterr().out
    assert "after c_i optimisation (keyframes)" in printed

    # An option given on the command line overrides the scene's setting (and changes the result).
    assert cli.main(["optimise", "--blend", str(path), "--reg-orig", "2.0", "--out", str(out)]) == 0
    rep2 = json.loads(out.read_text())
    assert rep2["settings"]["reg_orig"] == 2.0
    assert not np.allclose(np.asarray(rep2["keyframes"]["key_values"]), values_cli, atol=1e-4)


def test_cli_blend_picks_a_trial_and_refuses_demo_settings_and_unknown_trials(tmp_path, capsys):
    scene, rig, obj, act, keyed = build_scene()
    action_name = act.name
    path = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    out = tmp_path / "opt.json"
    assert cli.main(["optimise", "--blend", str(path), "--trial", "T1", "--max-iter", "1", "--out", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert rep["trial"] == action_name and rep["settings"]["max_iter"] == 1
    for extra, words in ((["--perturb", "0.3"], "demo settings"), (["--target-step", "2"], "keyed frames"),
                         (["--trial", "nope"], "no trial named 'nope'")):
        assert cli.main(["optimise", "--blend", str(path)] + extra) == 1
        err = capsys.readouterr().err.strip()
        assert words in err and "\n" not in err, err


def test_myoarm_operator_and_cli_blend_give_the_same_result(empty_scene, tmp_path, capsys):
    """The same with MyoArm selected (the scene's Arm model): Blender's Optimise and ``synergist
    optimise --blend FILE --model myoarm`` give the same r^2 per DoF (all seven, the table Optimise
    writes on the controls' Action) and the same keys. A short clip (0.4 s), MyoArm's own bake
    keyed every 8 frames as the target, c_1 halved, keys every 10 samples, one solver iteration."""
    from synergist.addon.scene import optimise, simulate as simulate_scene

    from test_myoarm_protocol_blender import keyed_bake
    from test_myoarm_rig import _myoarm_scene

    scene = empty_scene
    rig, obj, act = _myoarm_scene(scene)
    scene.frame_end = 40
    target = keyed_bake(scene, rig, every=8)
    s = scene.synergist_sim
    s.target_action, s.opt_max_iter, s.opt_key_step = target, 1, 10
    c1 = fcurves.find(act, ctl.path(ctl.synergy_prop(1)), id_data=obj)
    for kp in c1.keyframe_points:
        kp.co.y *= 0.5
    c1.update()
    path = tmp_path / "myoarm.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    # MyoArm's Simulate scores every DoF against the target Action's arm pose (issue 18, item 3)
    from synergist.addon.scene.arms.myoarm import simulate as simulate_myoarm

    sim_action, out = simulate_scene.simulate_scene(scene)
    simulated = json.loads(sim_action[simulate_myoarm.R2_KEY])
    assert s.has_result and set(simulated) == set(out.r2) and len(simulated) == 7
    assert list(s.r2) == [pytest.approx(out.r2[d], abs=1e-6) for d in ("shoulder_elv", "elbow_flexion", "flexion")]

    assert bpy.ops.synergist.optimise() == {"FINISHED"}
    blender = {r["dof"]: r for r in json.loads(act[optimise.REPORT_KEY])["table"]}
    for d, r in blender.items():  # Optimise's "before" is the Simulate just shown
        assert r["r2_before"] == pytest.approx(simulated[d], abs=1e-9), d
    shown = list(s.opt_r2_after)
    keys_blender = _keys(obj, act, 2)
    assert len(blender) == 7 and blender["elbow_flexion"]["r2_after"] > blender["elbow_flexion"]["r2_before"]

    out = tmp_path / "opt.json"
    assert cli.main(["optimise", "--blend", str(path), "--model", "myoarm", "--out", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert rep["model"] == "myoarm" and rep["target_action"] == "arm keys" and rep["settings"]["max_iter"] == 1
    kf = rep["keyframes"]
    rows = {r["dof"]: r for r in kf["table"]}
    assert set(rows) == set(blender) and kf["iterations"] >= 1
    for d, r in blender.items():
        for k in ("weight", "r2_before", "r2_after"):
            assert rows[d][k] == pytest.approx(r[k], abs=1e-6, nan_ok=True), (d, k)
    assert [kf["r2_after"][d] for d in ("shoulder_elv", "elbow_flexion", "flexion")] == pytest.approx(
        shown, abs=1e-6, nan_ok=True)  # the panel's three rows (float32)
    values_cli = np.asarray(kf["key_values"], float)
    for i, (frames, values) in enumerate(keys_blender):
        np.testing.assert_allclose(frames, 1.0 + np.asarray(kf["key_frames"], float)[i], atol=1e-6)
        np.testing.assert_allclose(values, values_cli[i], atol=1e-6)
    assert "keyframes:" in capsys.readouterr().out
    # MyoArm optimises the keys: the thesis arm's per-step method is refused in one line
    assert cli.main(["optimise", "--blend", str(path), "--method", "stepwise"]) == 1
    err = capsys.readouterr().err.strip()
    assert "MyoArm optimises the c_i keys" in err and "\n" not in err, err
