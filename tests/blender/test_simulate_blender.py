"""Simulation from the Blender scene (real bpy): the sim Action, the user's Action untouched,
a cancelled background job changes nothing, live updates, MJCF export."""

import threading

import bpy
import mujoco
import numpy as np
import pytest

import synergist
from synergist.addon.scene import armature, controls as ctl, rig as demo_rig, live, simulate as simulate_scene
from synergist.addon.bridge import fcurves
from synergist.addon import jobs
from synergist.demo import data as demo_data
from synergist.demo import targets as demo_targets
from synergist.sim.keys import reduce_keys

from planted_controls import key_planted_controls


def build_demo_scene(tol=None, seed=0):
    """The demo arm keyed from the planted synergies' simulated angles (2 s at 100 Hz), and
    its controls object keyed with the planted W and C (every frame, or reduced to ``tol``)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = 100
    W = demo_data.planted_W()
    C = demo_data.planted_C("7m", np.random.default_rng(seed))
    q = demo_targets.target_angles(W, C)
    T = C.shape[1]
    rig = demo_rig.create_arm_rig("DemoArm", demo_data.segment_lengths())
    mocap = fcurves.new_action("T1 mocap")
    demo_rig.key_arm_angles(rig, mocap, q)
    # A non-rotation channel that the sim Action must keep.
    fc = fcurves.ensure(mocap, 'pose.bones["upper_arm.R"].location', index=2, group="upper_arm.R", id_data=rig)
    fcurves.write_keys(fc, [1, T], [0.0, 0.01])
    scene.synergist.armature = rig
    idx = np.arange(T) if tol is None else reduce_keys(1.0 + np.arange(T), C, tol)
    obj, act = key_planted_controls(W, C, idx)
    scene.frame_start, scene.frame_end = 1, T
    return scene, rig, obj, mocap, q


def action_snapshot(action, id_data):
    return {(fc.data_path, fc.array_index): np.concatenate(fcurves.read_keys(fc))
            for fc in fcurves.all_fcurves(action, id_data)}


def assert_same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_simulate_bakes_sim_action_and_leaves_user_action_untouched():
    scene, rig, obj, mocap, q = build_demo_scene()
    before = action_snapshot(mocap, rig)
    action, out = simulate_scene.simulate_scene(scene)
    assert action.name == "DemoArm Synergist sim" and action != mocap
    assert_same(before, action_snapshot(mocap, rig))
    assert fcurves.active_action(rig) == action and scene.synergist_sim.target_action == mocap
    # The planted synergies reproduce the planted motion: the whole chain (muscle map, frames,
    # q0, model from the rig) is consistent.
    assert min(out.r2.values()) > 0.999, out.r2
    np.testing.assert_allclose(armature.target_angles(simulate_scene.bone_map(scene), action,
                                                      simulate_scene.scene_frames(scene)), out.q, atol=1e-4)
    # Other channels of the target are carried over into the sim Action.
    assert fcurves.find(action, 'pose.bones["upper_arm.R"].location', 2, id_data=rig) is not None
    # Simulating again replaces the sim Action instead of piling up copies.
    simulate_scene.simulate_scene(scene)
    assert [a.name for a in bpy.data.actions if "Synergist sim" in a.name] == ["DemoArm Synergist sim"]
    assert_same(before, action_snapshot(mocap, rig))


def test_wrong_muscle_map_is_a_one_line_error():
    scene, *_ = build_demo_scene(tol=0.01)
    scene.synergist_sim.emg_m3 = "Biceps"
    with pytest.raises(synergist.errors.SynergistError, match="no weights for muscle 'Biceps'"):
        simulate_scene.gather(scene)
    with pytest.raises(RuntimeError, match="no weights for muscle 'Biceps'"):  # the operator's report
        bpy.ops.synergist.simulate()
    assert bpy.data.actions.get("DemoArm Synergist sim") is None


def test_operator_runs_headless_and_reduced_keys_still_fit():
    scene, rig, obj, mocap, q = build_demo_scene(tol=0.005)
    assert bpy.ops.synergist.simulate() == {"FINISHED"}
    s = scene.synergist_sim
    assert s.has_result and s.sim_action.name == "DemoArm Synergist sim"
    assert min(s.r2) > 0.95, tuple(s.r2)
    # Switching back shows the target (untouched), forward shows the sim.
    assert bpy.ops.synergist.show_motion(which="TARGET") == {"FINISHED"}
    assert fcurves.active_action(rig) == mocap
    s.show_sim = True
    assert fcurves.active_action(rig) == s.sim_action


def test_cancelled_background_simulation_changes_nothing():
    scene, rig, obj, mocap, q = build_demo_scene(tol=0.01)
    before_mocap = action_snapshot(mocap, rig)
    before_ctl = action_snapshot(fcurves.active_action(obj), obj)
    actions_before = {a.name for a in bpy.data.actions}
    inp = simulate_scene.gather(scene)
    gate, ran = threading.Event(), []

    def fn(progress):
        gate.wait(5.0)  # hold the worker until the test has pressed "Esc"
        ran.append("started")
        out = simulate_scene.compute(inp, progress)
        ran.append(out)
        return out

    job = jobs.Job(fn, "Simulate").start()
    job.cancel()
    gate.set()
    assert job.join(5.0)
    assert isinstance(job.error, jobs.Cancelled) and job.result is None
    assert ran == ["started"]  # compute stopped at its first progress report
    assert {a.name for a in bpy.data.actions} == actions_before
    assert fcurves.active_action(rig) == mocap
    assert_same(before_mocap, action_snapshot(mocap, rig))
    assert_same(before_ctl, action_snapshot(fcurves.active_action(obj), obj))
    # The same path not cancelled applies.
    job2 = jobs.Job(lambda p: simulate_scene.compute(inp, p)).start()
    assert job2.join(5.0) and job2.error is None
    assert simulate_scene.apply(scene, inp, job2.result).name == "DemoArm Synergist sim"


def test_live_update_follows_a_key_edit():
    """Live mode re-simulates on each key edit and matches a full simulation (its speed is
    measured by bench/live.py, not here)."""
    scene, rig, obj, mocap, q = build_demo_scene(tol=0.01)
    simulate_scene.simulate_scene(scene)
    scene.synergist_sim.live = True  # enables the handler and does a first update
    try:
        sim_action = scene.synergist_sim.sim_action
        path = 'pose.bones["forearm.R"].rotation_euler'
        fc_sim = fcurves.find(sim_action, path, 0, id_data=rig)
        for k in range(5):
            # fetched anew each time: the controls' own handler rewrites that Action's curves
            c1 = fcurves.find(fcurves.active_action(obj), ctl.path(ctl.synergy_prop(1)), id_data=obj)
            before = fcurves.read_keys(fc_sim)[1].copy()
            key = c1.keyframe_points[len(c1.keyframe_points) // 2]
            key.co.y = float(np.clip(key.co.y * (0.85 if k % 2 else 1.1), 0, 1))
            key.handle_left.y = key.handle_right.y = key.co.y
            c1.update()
            live.on_depsgraph_update(scene)  # what Blender calls after the edit
            after = fcurves.read_keys(fc_sim)[1]
            assert np.abs(after - before).max() > 1e-4  # the rig's sim motion changed
            assert live.last_error() == ""
        # No change: no re-simulation.
        assert live.update_now(scene) is None
        # The baked keys equal a fresh full simulation of the edited curves.
        _, out = simulate_scene.simulate_scene(scene)
        np.testing.assert_allclose(fcurves.read_keys(fcurves.find(scene.synergist_sim.sim_action, path, 0,
                                                                  id_data=rig))[1], out.q[:, 1], atol=1e-5)
    finally:
        scene.synergist_sim.live = False
    assert live.on_depsgraph_update not in bpy.app.handlers.depsgraph_update_post


def test_export_mjcf_loads_in_mujoco(tmp_path):
    from synergist.operators.export_mjcf import export_scene_mjcf

    scene, rig, *_ = build_demo_scene(tol=0.05)
    path = export_scene_mjcf(scene, tmp_path / "arm.xml")
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nu == 6 and model.njnt == 3
    assert bpy.ops.synergist.export_mjcf(filepath=str(tmp_path / "op.xml")) == {"FINISHED"}
    assert (tmp_path / "op.xml").read_text() == path.read_text()


def test_simulation_panel_draws_mapping_results_and_adaptation():
    from layout_recorder import draw_panel
    from synergist.panels.simulation_panel import SYNERGIST_PT_simulation

    scene, rig, *_ = build_demo_scene(tol=0.01)
    rec = draw_panel(SYNERGIST_PT_simulation)
    assert [c[1][1] for c in rec.calls if c[0] == "prop_search"] == ["bone_upper_arm", "bone_forearm", "bone_hand"]
    assert [p for p in rec.names("prop") if p.startswith("emg_")] == [f"emg_m{k}" for k in range(1, 7)]
    for op in ("synergist.simulate", "synergist.adapt", "synergist.export_mjcf", "synergist.detect_bones"):
        assert op in rec.names("operator")
    labels = [c[2].get("text", "") for c in rec.calls if c[0] == "label"]
    assert any("upper_arm.R, forearm.R, hand.R" in t for t in labels)
    simulate_scene.simulate_scene(scene)
    labels = [c[2].get("text", "") for c in draw_panel(SYNERGIST_PT_simulation).calls if c[0] == "label"]
    assert any(t.startswith("r² sho 1.000") for t in labels), labels
    assert bpy.ops.synergist.detect_bones() == {"FINISHED"}
    assert scene.synergist_sim.bone_hand == "hand.R"


def test_adaptation_headless_improves_a_perturbed_model():
    import json

    from synergist.addon.scene import adapt as adapt_scene
    from synergist.sim.thesis import adapt as sim_adapt

    scene, rig, *_ = build_demo_scene(tol=0.005)
    bmap = simulate_scene.bone_map(scene)
    desc = armature.description_from_rig(bmap)
    scene.synergist_sim.adapted_desc = json.dumps(sim_adapt.perturb(desc, 0.2, seed=3))
    scene.synergist_sim.adapt_starts = 1
    action, res = adapt_scene.adapt_scene(scene, dofs=("elbow",), max_iter=10)
    print("adapt r2 elbow", res.r2_before["elbow"], "->", res.r2_after["elbow"], f"{res.seconds:.1f} s")
    assert res.r2_after["elbow"] > res.r2_before["elbow"]
    assert json.loads(scene.synergist_sim.adapted_desc) == res.desc
    assert scene.synergist_sim.r2[1] == pytest.approx(res.r2_after["elbow"], abs=1e-3)


def test_verbs_read_their_inputs_from_a_blend(tmp_path, capsys):
    import argparse

    from synergist.addon import blend_inputs
    from synergist import cli

    scene, rig, obj, mocap, q = build_demo_scene()
    path = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    W, trials, rate, desc = blend_inputs.load_inputs(argparse.Namespace(blend=str(path), trial=None, desc=None))
    np.testing.assert_allclose(W, demo_data.planted_W(), atol=1e-6)  # rows m1..m6 = DeltA..WrstE
    assert rate == 100.0 and [t["name"] for t in trials] == ["T1"]
    np.testing.assert_allclose(trials[0]["q"], q, atol=1e-4)
    assert desc["segments"][0]["length_m"] == pytest.approx(demo_data.segment_lengths()["upper_arm"], rel=1e-5)
    assert cli.main(["simulate", "--blend", str(path)]) == 0
    out = capsys.readouterr().out
    r2 = {line.split()[1]: float(line.split()[2]) for line in out.splitlines() if line.startswith("r2 ")}
    assert min(r2.values()) > 0.999, out
    assert cli.main(["simulate", "--blend", str(tmp_path / "missing.blend")]) == 1


def test_scene_rate_not_dividing_1khz_simulates_at_100_hz():
    scene, rig, obj, mocap, q = build_demo_scene(tol=0.01)
    scene.render.fps = 24  # 1000 / 24 is no whole number of physics steps
    scene.synergist_sim.show_sim = False  # bake without showing: the rig keeps its target
    inp = simulate_scene.gather(scene)
    assert inp.rate_hz == 100.0 and inp.sim_frames[1] - inp.sim_frames[0] == pytest.approx(0.24)
    action, out = simulate_scene.simulate_scene(scene)
    assert out.q.shape == (200, 3) and np.all(np.isfinite(out.q))
    fc = fcurves.find(action, 'pose.bones["hand.R"].rotation_euler', 0, id_data=rig)
    np.testing.assert_array_equal(fcurves.read_keys(fc)[0], np.arange(1.0, 201.0))
    assert fcurves.active_action(rig) == mocap


def test_posture_dependent_moment_arms_from_the_panel_setting():
    """Moment arms 'Posture-dependent' builds the wrapping-tendon model from the rig; the
    planted synergies then move the arm differently from the constant-arm targets."""
    scene, rig, obj, mocap, q = build_demo_scene()
    s = scene.synergist_sim
    desc = simulate_scene.description(scene, simulate_scene.bone_map(scene))
    assert desc["settings"]["moment_arms"] == "constant"
    s.moment_arms = "WRAPPING"
    desc = simulate_scene.description(scene, simulate_scene.bone_map(scene))
    assert desc["settings"]["moment_arms"] == "wrapping"
    model = simulate_scene.model_for(desc)
    assert model.ntendon == 6 and all(model.tendon_num[k] > 2 for k in range(6))  # sites + wraps
    _, out = simulate_scene.simulate_scene(scene)
    assert np.all(np.isfinite(out.q))
    assert min(out.r2.values()) < 0.999  # the motion differs from the constant-arm targets


def test_sim_action_keeps_the_mocaps_rotation_off_the_hinge():
    """Only the hinge angle is muscle-driven: the mocap's swing (here 0.3 rad about the upper
    arm's local Z, an abduction-like rotation) is carried into the sim Action unchanged."""
    scene, rig, obj, mocap, q = build_demo_scene()
    T = q.shape[0]
    frames = 1.0 + np.arange(T)
    fc = fcurves.ensure(mocap, 'pose.bones["upper_arm.R"].rotation_euler', index=2, id_data=rig)
    fcurves.write_keys(fc, frames, np.full(T, 0.3), interpolation="LINEAR")
    before = action_snapshot(mocap, rig)
    action, out = simulate_scene.simulate_scene(scene)
    assert_same(before, action_snapshot(mocap, rig))
    bmap = simulate_scene.bone_map(scene)
    # the hinge angles of the sim Action are the simulated ones ...
    np.testing.assert_allclose(armature.target_angles(bmap, action, frames), out.q, atol=1e-4)
    # ... and the rotation off the hinge is the mocap's
    zs = fcurves.evaluate(fcurves.find(action, 'pose.bones["upper_arm.R"].rotation_euler', 2, id_data=rig), frames)
    np.testing.assert_allclose(zs, 0.3, atol=1e-5)
    xs = fcurves.evaluate(fcurves.find(action, 'pose.bones["upper_arm.R"].rotation_euler', 0, id_data=rig), frames)
    np.testing.assert_allclose(xs, out.q[:, 0], atol=1e-4)
