"""Throw to Target in real bpy (issue 13 item 2): new c_i keys for a target Empty or a release
speed, the arm re-simulated and baked, the ball held by the hand until release and then flying
to where the report says it lands; old curves in a backup; a cancelled job changes nothing; on
MyoArm too (issue 17)."""

import json

import bpy
import numpy as np
import pytest

from synergist.addon import jobs
from synergist.addon.bridge import fcurves
from synergist.operators import throw as throw_op
from synergist.addon.scene import backups, throw
from synergist.sim import direct
from synergist.errors import SynergistError

from myoarm_clip import fast_myoarm, myoarm_clip_scene  # noqa: F401  (fixture)
from test_simulate_blender import build_demo_scene
from ui_driver import StandIn, UIContext, cancel_while_running, compute_stops_when_cancelled, event, run_modal


def curves_snapshot(obj, action):
    """Keys and handles of the synergy and weight curves of ``action``."""
    out = {}
    for fc in fcurves.all_fcurves(action, obj):
        if fc.data_path.startswith(('["synergy_', '["weight_')):
            kp = fc.keyframe_points
            buf = [np.empty(2 * len(kp), dtype=np.float32) for _ in range(3)]
            for b, what in zip(buf, ("co", "handle_left", "handle_right")):
                kp.foreach_get(what, b)
            out[(fc.data_path, fc.array_index)] = np.concatenate(buf)
    return out


def assert_same(a, b):
    assert a.keys() == b.keys() and a
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=str(k))


def scene_with_target(dx=0.1, z=0.3):
    """The demo scene (rig, target Action, planted controls reduced to keys) and an Empty ``dx`` m
    beyond where the current throw comes down through height ``z``."""
    scene, rig, obj, mocap, q = build_demo_scene(tol=0.01)
    from synergist.addon.scene import simulate as simulate_scene

    # Only the hinges move (the demo scene's extra upper-arm location channel removed): the
    # rig's hand is the model's hand.
    fc = fcurves.find(mocap, 'pose.bones["upper_arm.R"].location', 2, id_data=rig)
    fcurves.remove(mocap, fc, rig)
    scene.frame_end += 60  # room after the clip for the ball to land inside the scene

    sim = simulate_scene.gather(scene)
    arm, W, _ = throw.room("thesis").throw_arm(sim, sim.W[0], 2)
    first = direct.original_release(arm, W, sim.C, land_z_m=z)
    empty = bpy.data.objects.new("Target", None)
    scene.collection.objects.link(empty)
    empty.location = (first["landing_m"][0] + dx, first["landing_m"][1], z)
    s = scene.synergist_sim
    s.throw_goal, s.throw_target = "TARGET", empty
    return scene, rig, obj, fcurves.active_action(obj), empty, first


def test_throw_to_target_lands_the_baked_ball_where_the_report_says():
    scene, rig, obj, act, empty, first = scene_with_target()
    before = curves_snapshot(obj, act)
    assert bpy.ops.synergist.throw_to_target() == {"FINISHED"}
    rep = json.loads(scene.synergist_sim.throw_report)
    print("throw", rep["errors"], rep["message"], f"{rep['seconds']:.2f} s")
    target = np.array(empty.location)
    assert rep["goal"]["landing_m"] == pytest.approx(list(target))
    assert rep["errors"]["landing_m"] < 0.1 and rep["landing_scene_frame"] <= scene.frame_end
    # The baked ball: at its landing frame it is where the report says it lands (and on the target).
    ball = bpy.data.objects[rep["ball"]]
    at_land = throw.evaluated_world(scene, rep["landing_scene_frame"], ball)
    assert np.linalg.norm(at_land - np.array(rep["landing_m"])) < 0.05
    assert np.linalg.norm(at_land - target) < 0.1
    assert np.array(bpy.data.objects[rep["landing_object"]].location) == pytest.approx(rep["landing_m"], abs=1e-6)
    # At the release frame the ball is in the hand (the evaluated hand bone of the re-simulated rig).
    f_rel = rep["release_scene_frame"]
    hand = throw.evaluated_world(scene, f_rel, rig, "hand.R")
    assert np.linalg.norm(throw.evaluated_world(scene, f_rel, ball) - hand) < 1e-3
    assert np.linalg.norm(hand - np.array(rep["achieved"]["release_position_m"])) < 1e-3  # the model's release
    assert rep["hand_offset_m"] < 1e-3 and rep["landing_scene_error_m"] < 0.1
    assert 20 < f_rel <= scene.frame_end - 60  # the recorded release, inside the clip
    # Held before (the hand moves, the ball with it), free after the release (it leaves the hand).
    early = f_rel - 20
    assert np.linalg.norm(throw.evaluated_world(scene, early, ball) - throw.evaluated_world(scene, early, rig, "hand.R")) < 1e-3
    later = f_rel + 5
    assert np.linalg.norm(throw.evaluated_world(scene, later, ball) - throw.evaluated_world(scene, later, rig, "hand.R")) > 0.02
    # The old c_i keys are in a backup Action; the controls' curves were rewritten.
    found = backups.backups(act.name)
    assert len(found) == 1 and backups.info(found[0])["operation"] == "Throw to Target"
    assert_same(before, curves_snapshot(obj, found[0]))
    with pytest.raises(AssertionError):
        assert_same(before, curves_snapshot(obj, act))
    # The arm was re-simulated and baked into the sim Action shown on the rig.
    s = scene.synergist_sim
    assert s.sim_action is not None and fcurves.active_action(rig) == s.sim_action and s.has_result
    assert fcurves.active_action(obj) == act


def test_release_speed_goal_in_percent_and_the_modal_path(monkeypatch):
    scene, rig, obj, mocap, q = build_demo_scene(tol=0.01)
    scene.frame_end += 60  # room after the clip for the ball to land inside the scene
    s = scene.synergist_sim
    s.throw_goal, s.throw_speed_percent = "PERCENT", 10.0
    monkeypatch.setattr(jobs, "_interactive", lambda context: True)
    ctx = UIContext()
    op = StandIn(throw_op.SYNERGIST_OT_throw_to_target)
    assert op.invoke(ctx, event("NONE")) == {"RUNNING_MODAL"}
    assert run_modal(op, ctx) == {"FINISHED"}
    assert ("progress", 100) in ctx.window_manager.calls
    rep = json.loads(s.throw_report)
    assert rep["goal"]["release_speed_m_s"] == pytest.approx(1.10 * rep["original"]["release_speed_m_s"])
    assert abs(rep["errors"]["release_speed_relative"]) < 0.02
    # The ball still lands where the report says (landing height z = 0 without a target).
    ball = bpy.data.objects[rep["ball"]]
    at_land = throw.evaluated_world(scene, rep["landing_scene_frame"], ball)
    assert np.linalg.norm(at_land - np.array(rep["landing_m"])) < 0.05 and abs(at_land[2]) < 1e-6
    # This scene's target Action also moves the upper arm 1 cm along its bone (a location channel
    # the simulation keeps): the goals are measured on the rig's hand in the scene, so the baked
    # hand is where the checked flight starts.
    hand = throw.evaluated_world(scene, rep["release_scene_frame"], rig, "hand.R")
    assert rep["hand_offset_m"] == pytest.approx(
        np.linalg.norm(hand - np.array(rep["achieved"]["release_position_m"])), abs=1e-6)
    assert rep["hand_offset_m"] < 1e-3
    assert np.linalg.norm(throw.evaluated_world(scene, rep["release_scene_frame"], ball) - hand) < 1e-3
    lines = throw.report_lines(rep)
    assert not any("nan" in line for line in lines)
    assert lines[0].startswith("speed goal") and any(line.startswith("landing ") for line in lines)
    assert op.reports[-1][0] == "INFO" and "Thrown in" in op.reports[-1][1]
    # A second throw reuses the ball; its previous flight is stashed, not lost.
    first_action = fcurves.active_action(ball).name
    s.throw_goal, s.throw_speed_m_s = "SPEED", 0.9 * rep["achieved"]["release_speed_m_s"]
    assert bpy.ops.synergist.throw_to_target() == {"FINISHED"}
    rep2 = json.loads(s.throw_report)
    assert rep2["ball"] == ball.name and abs(rep2["errors"]["release_speed_relative"]) < 0.02
    assert [backups.info(b)["of"] for b in backups.backups(first_action)] == [first_action]


def _thesis_throw_scene():
    scene, rig, obj, act, empty, first = scene_with_target()
    return scene, obj, act


def _myoarm_throw_scene():
    scene, rig, obj, act, clip, q = myoarm_clip_scene()
    scene.synergist_sim.throw_goal = "PERCENT"
    return scene, obj, act


@pytest.mark.parametrize("arm", ["thesis", "myoarm"])
def test_cancelled_throw_changes_nothing(monkeypatch, fast_myoarm, arm):
    scene, obj, act = {"thesis": _thesis_throw_scene, "myoarm": _myoarm_throw_scene}[arm]()
    before = curves_snapshot(obj, act)
    objects = {o.name for o in bpy.data.objects}
    actions = {a.name for a in bpy.data.actions}
    inp = throw.gather(scene)
    compute_stops_when_cancelled(throw.compute, inp)
    # Esc while the worker runs: the job ends Cancelled and nothing is applied.
    cancel_while_running(monkeypatch, throw_op.SYNERGIST_OT_throw_to_target, throw.compute, join_s=10.0)
    assert {o.name for o in bpy.data.objects} == objects and {a.name for a in bpy.data.actions} == actions
    assert_same(before, curves_snapshot(obj, act))
    assert scene.synergist_sim.throw_report == "" and not backups.backups()


def test_throw_refuses_bad_input():
    scene, rig, obj, mocap, q = build_demo_scene(tol=0.01)
    s = scene.synergist_sim
    s.throw_goal = "TARGET"
    assert not throw_op.SYNERGIST_OT_throw_to_target.poll(bpy.context)  # no target Empty yet
    s.throw_goal, s.throw_release_frame = "SPEED", 5000
    with pytest.raises(RuntimeError, match="release frame 5000 is outside"):
        bpy.ops.synergist.throw_to_target()
    assert s.throw_report == ""


def test_throw_panel_shows_goal_and_achieved():
    from layout_recorder import draw_panel
    from synergist.panels.throw_panel import SYNERGIST_PT_throw

    scene, rig, obj, act, empty, first = scene_with_target()
    rec = draw_panel(SYNERGIST_PT_throw)
    assert {"synergist.throw_to_target", "synergist.restore_backup"} <= set(rec.names("operator"))
    labels = [c[2].get("text", "") for c in rec.calls if c[0] == "label"]
    assert "No throw yet" in labels
    throw.throw_scene(scene)
    rec = draw_panel(SYNERGIST_PT_throw)
    labels = [c[2].get("text", "") for c in rec.calls if c[0] == "label"]
    assert any(t.startswith("target ") and " m off (tolerance 0.5 m)" in t for t in labels)
    assert not any("nan" in t for t in labels)
    assert any(t.startswith("landing ") and t.endswith(" m") for t in labels)


def test_throw_on_myoarm_meets_a_release_speed_goal(fast_myoarm):
    """MyoArm (issue 17): +10 % release speed on the clip's throw (the c_i keys of the last 0.3 s
    before the hand-speed peak re-optimised through sim/direct.py on the scene's MyoArm), the arm
    re-simulated and baked, the ball leaving the rig's hand with the model's release velocity."""
    scene, rig, obj, act, clip, q_clip = myoarm_clip_scene()
    scene.frame_end += 60  # room after the clip for the ball to land inside the scene
    s = scene.synergist_sim
    s.throw_goal, s.throw_speed_percent = "PERCENT", 10.0
    before = curves_snapshot(obj, act)
    assert bpy.ops.synergist.throw_to_target() == {"FINISHED"}
    rep = json.loads(s.throw_report)
    print("throw (myoarm)", rep["original"]["release_speed_m_s"], rep["achieved"]["release_speed_m_s"],
          rep["errors"], rep["message"], f"{rep['seconds']:.2f} s", "hand offset", rep["hand_offset_m"])
    assert rep["goal"]["release_speed_m_s"] == pytest.approx(1.10 * rep["original"]["release_speed_m_s"])
    assert abs(rep["errors"]["release_speed_relative"]) < 0.02
    # the old keys in a backup, the new ones on the controls, the arm re-simulated and shown
    found = backups.backups(act.name)
    assert len(found) == 1 and backups.info(found[0])["operation"] == "Throw to Target"
    assert_same(before, curves_snapshot(obj, found[0]))
    with pytest.raises(AssertionError):
        assert_same(before, curves_snapshot(obj, act))
    assert s.sim_action is not None and s.sim_action["synergist_model"] == "myoarm"
    assert fcurves.active_action(rig) == s.sim_action
    # the ball: in the rig's hand at release, then free, landing where the report says
    ball = bpy.data.objects[rep["ball"]]
    hand_bone = throw.room("myoarm").hand_bone(throw.gather(scene).sim)
    f_rel = rep["release_scene_frame"]
    hand = throw.evaluated_world(scene, f_rel, rig, hand_bone)
    assert np.linalg.norm(throw.evaluated_world(scene, f_rel, ball) - hand) < 1e-3
    at_land = throw.evaluated_world(scene, rep["landing_scene_frame"], ball)
    assert np.linalg.norm(at_land - np.array(rep["landing_m"])) < 0.05
    assert rep["hand_offset_m"] == pytest.approx(
        np.linalg.norm(hand - np.array(rep["model_achieved"]["release_position_m"])), abs=1e-6)



def test_throw_on_myoarm_aims_at_a_target_in_the_scene(fast_myoarm):
    """MyoArm: a target Empty 0.1 m beyond the clip's landing (z = 0.3 m); the model's world is the
    scene's shifted by the trunk's start (``scene_shift``), so the goal and the report are in the
    scene's coordinates. The model's ball lands on the target; the baked one leaves the rig's hand
    (``hand_offset_m`` from the model's: MyoArm's own segment lengths) and lands off by about as much."""
    scene, rig, obj, act, clip, q_clip = myoarm_clip_scene()
    scene.frame_end += 60  # room after the clip for the ball to land inside the scene
    s = scene.synergist_sim
    s.throw_goal = "PERCENT"
    inp = throw.gather(scene)
    arm, W, shift = throw.room("myoarm").throw_arm(inp.sim, inp.W, 2)
    first = direct.original_release(arm, W, inp.sim.C, land_z_m=0.3)
    land = np.asarray(first["landing_m"]) + shift
    empty = bpy.data.objects.new("Target", None)
    scene.collection.objects.link(empty)
    empty.location = (land[0] + 0.1, land[1], 0.3)
    s.throw_goal, s.throw_target = "TARGET", empty
    rep = throw.throw_scene(scene)
    print("throw to target (myoarm)", rep["errors"], rep["message"], f"{rep['seconds']:.2f} s",
          "scene error", rep["landing_scene_error_m"], "hand offset", rep["hand_offset_m"])
    assert rep["goal"]["landing_m"] == pytest.approx(list(empty.location))
    assert rep["errors"]["landing_m"] < 0.1
    # measured: model 2e-5 m, scene 0.089 m with the rig's hand 0.10 m off the model's at release
    assert rep["hand_offset_m"] < 0.15 and rep["landing_scene_error_m"] < 0.15


# --- issue 18: a throw that is true, at an Empty 18 m away ---------------------------------------

def far_target_scene(z=0.0, distance_m=18.0, bearing_deg=0.0):
    """The pitching clip (the thesis arm's planted throw baked onto the demo rig, 60 frames of room
    after it) and an Empty "Target" ``distance_m`` from the shoulder along the clip's throwing
    direction (the horizontal release velocity at the recorded release) turned by ``bearing_deg``,
    at height ``z``."""
    scene, rig, obj, act, empty, first = scene_with_target()
    inp = throw.gather(scene)
    shoulder = inp.hand.shoulder()
    v = np.asarray(first["release_velocity_m_s"])
    a = np.arctan2(v[1], v[0]) + np.radians(bearing_deg)
    empty.location = (shoulder[0] + distance_m * np.cos(a), shoulder[1] + distance_m * np.sin(a), z)
    bpy.context.view_layer.update()
    return scene


def baked_landing(scene, ball, z):
    """Where the baked ball (its evaluated world position, frame by frame) comes down through
    height ``z``: (point (3,), fractional frame), or None if it does not inside the scene."""
    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    pos = np.array([throw.evaluated_world(scene, f, ball) for f in frames])
    below = np.flatnonzero((pos[:-1, 2] > z + 1e-5) & (pos[1:, 2] <= z + 1e-5))  # float32 keys
    if not below.size:
        return None
    i = int(below[-1])
    w = (pos[i, 2] - z) / (pos[i, 2] - pos[i + 1, 2])
    return pos[i] + w * (pos[i + 1] - pos[i]), frames[i] + w


@pytest.mark.parametrize("z", [0.0, 0.8])
def test_throw_at_an_empty_18_m_away_lands_within_tolerance_or_changes_nothing(z):
    """Issue 18 'Done when': the baked ball lands within 0.5 m of the Empty, or the operator fails
    with the miss distance and the scene is unchanged (every Action's keys, every object, every
    Synergist property, the Texts). The demo throw (about 2 m/s at release) cannot reach 18 m:
    measured, it fails with the miss."""
    from test_transactions import assert_unchanged, scene_snapshot, settle

    scene = far_target_scene(z)
    empty = scene.synergist_sim.throw_target
    inp = throw.gather(scene)
    assert 20 < inp.release_frame < 200  # the recorded release: inside the clip, not the start-up nor after it
    settle()
    before = scene_snapshot()
    try:
        result = bpy.ops.synergist.throw_to_target()
    except RuntimeError as exc:
        print("throw 18 m, z", z, "->", exc)
        assert "m from Target" in str(exc) and "nan" not in str(exc)
        miss = float(str(exc).split("lands ")[1].split(" m")[0])
        assert np.isfinite(miss) and miss > 0.5
        assert_unchanged(before, scene_snapshot())
        return
    assert result == {"FINISHED"}
    rep = json.loads(scene.synergist_sim.throw_report)
    ball = bpy.data.objects[rep["ball"]]
    found = baked_landing(scene, ball, z)
    assert found is not None, "the ball does not come down inside the scene"
    assert np.linalg.norm(found[0] - np.array(empty.location)) <= 0.5


def test_throw_lands_true_on_a_reachable_target_off_the_throwing_plane():
    """A target 1.2 m from the shoulder (the demo throw reaches about 1.1 m), 20 deg off the clip's throwing direction: the heading is turned about the
    vertical through the shoulder and the baked ball (evaluated frame by frame) lands within the
    tolerance; its keys stay inside the scene range; every reported number is finite."""
    scene = far_target_scene(0.3, distance_m=1.2, bearing_deg=20.0)
    empty = scene.synergist_sim.throw_target
    assert bpy.ops.synergist.throw_to_target() == {"FINISHED"}
    rep = json.loads(scene.synergist_sim.throw_report)
    print("throw off-plane", rep["turn_deg"], rep["landing_scene_error_m"], rep["rounds"], f"{rep['seconds']:.2f} s")
    assert abs(rep["turn_deg"]) > 5.0
    ball = bpy.data.objects[rep["ball"]]
    found = baked_landing(scene, ball, 0.3)
    assert found is not None and np.linalg.norm(found[0] - np.array(empty.location)) <= 0.5
    assert rep["ball_last_frame"] <= scene.frame_end
    for fc in fcurves.all_fcurves(fcurves.active_action(ball), ball):
        assert fcurves.read_keys(fc)[0].max() <= scene.frame_end
    assert not any("nan" in line for line in throw.report_lines(rep))


def test_throw_refuses_a_target_behind_the_character():
    from test_transactions import assert_unchanged, scene_snapshot, settle

    scene = far_target_scene(0.0, distance_m=3.0, bearing_deg=150.0)
    settle()
    before = scene_snapshot()
    with pytest.raises(RuntimeError, match=r"Target is [+-]1[45]\d\.\d deg off the character's throwing direction"):
        bpy.ops.synergist.throw_to_target()
    assert_unchanged(before, scene_snapshot())


def test_release_is_the_recorded_one_a_marker_or_the_given_frame():
    """The release frame: the target Action's hand-speed peak inside the clip (the source's, not the
    model's start-up transient nor the held pose after the clip), else a timeline marker "release",
    else the panel's frame; each must leave a frame either side inside the clip."""
    scene, rig, obj, act, empty, first = scene_with_target()
    tails = np.array([throw.evaluated_world(scene, f, rig, "hand.R") for f in range(1, 201)])
    speed = np.linalg.norm(tails[2:] - tails[:-2], axis=1)
    assert throw.gather(scene).release_frame == 2 + int(np.argmax(speed))
    scene.timeline_markers.new("Release", frame=150)
    assert throw.gather(scene).release_frame == 150
    scene.synergist_sim.throw_release_frame = 160
    assert throw.gather(scene).release_frame == 160
    scene.synergist_sim.throw_release_frame = 230  # in the scene's held pose after the clip's last key
    with pytest.raises(SynergistError, match="release frame 230 is outside the clip's frames"):
        throw.gather(scene)


def test_throw_on_a_posed_mixamo_pitcher_lands_from_the_posed_hand():
    """The Mixamo pitch rig (object scale 0.01 rotated 90 deg about X, quaternions, hinges about
    local -Z) whose target Action strides, drops and turns the chest while the arm throws: the posed
    hand is far from the rest-space arm the thesis model is built from. The goals are measured on
    the posed hand: the baked rig's hand at release is where the checked flight starts, the heading
    turn keeps the hand on it, and the baked ball (evaluated frame by frame) lands within the
    tolerance of an Empty 0.3 m beyond the clip's own landing and 15 deg to its side."""
    from throw_rigs import mixamo_pitch_scene

    scene, rig, obj, act = mixamo_pitch_scene()
    s = scene.synergist_sim
    s.throw_goal = "PERCENT"
    inp = throw.gather(scene)
    assert 20 < inp.release_frame < 200
    rest_shoulder = np.array(inp.sim.desc["shoulder_pos_m"])
    assert np.linalg.norm(inp.hand.shoulder() - rest_shoulder) > 0.3  # posed far from the rest space
    arm, W, _ = throw.room("thesis").throw_arm(inp.sim, inp.W, 2, inp.hand)
    first = direct.original_release(arm, W, inp.sim.C, release_frame=inp.release_sample, land_z_m=0.0)
    sh = inp.hand.shoulder()
    land = np.array(first["landing_m"]) - sh
    r, a = np.hypot(land[0], land[1]) + 0.3, np.arctan2(land[1], land[0]) + np.radians(15.0)
    empty = bpy.data.objects.new("Target", None)
    scene.collection.objects.link(empty)
    empty.location = (sh[0] + r * np.cos(a), sh[1] + r * np.sin(a), 0.0)
    s.throw_goal, s.throw_target = "TARGET", empty
    assert bpy.ops.synergist.throw_to_target() == {"FINISHED"}
    rep = json.loads(s.throw_report)
    print("mixamo pitcher", rep["turn_deg"], rep["landing_scene_error_m"], rep["hand_offset_m"], rep["rounds"],
          f"{rep['seconds']:.2f} s")
    f_rel = rep["release_scene_frame"]
    hand = throw.evaluated_world(scene, f_rel, rig, inp.hand_bone)
    assert rep["hand_offset_m"] < 1e-3 and np.linalg.norm(hand - rep["achieved"]["release_position_m"]) < 1e-3
    ball = bpy.data.objects[rep["ball"]]
    assert np.linalg.norm(throw.evaluated_world(scene, f_rel, ball) - hand) < 1e-3
    found = baked_landing(scene, ball, 0.0)
    assert found is not None and np.linalg.norm(found[0] - np.array(empty.location)) <= 0.5
    # the baked hand's velocity at release (central differences of the frames either side) is the ball's
    v = (throw.evaluated_world(scene, f_rel + 1, rig, inp.hand_bone)
         - throw.evaluated_world(scene, f_rel - 1, rig, inp.hand_bone)) * scene.render.fps / 2
    assert np.linalg.norm(v - np.array(rep["achieved"]["release_velocity_m_s"])) < 1e-3
