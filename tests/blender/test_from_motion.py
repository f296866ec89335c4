"""From Motion in real bpy (issue 13 item 1): synergies from joint angles alone (no EMG), written
into the controls object exactly as Extract writes them, with the report; a cancelled job changes
nothing; on MyoArm (issue 17) from the target Action's arm poses, replayed by MyoArm's Simulate."""

import json
from pathlib import Path

import bpy
import numpy as np
import pytest

from synergist.addon.bridge import fcurves
from synergist.operators import from_motion as from_motion_op
from synergist.addon.scene import controls as ctl, from_motion

from myoarm_clip import fast_myoarm, myoarm_clip_scene  # noqa: F401  (fixture)
from test_simulate_blender import build_demo_scene
from test_throw_to_target import assert_same, curves_snapshot
from ui_driver import cancel_while_running, compute_stops_when_cancelled

PITCH = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real-throws" / \
    "000870_003252_74_195_002_FF_808.c3d"


def quick(scene, n=2, refine=False):
    """Model order N fixed, few restarts, no keyframe refinement: a test-sized run."""
    ex = scene.synergist
    ex.n_mode, ex.n_fixed, ex.restarts = "FIXED", n, 2
    scene.synergist_sim.motion_refine = refine


def weights(obj, action):
    """W (muscles x N) from the controls' constant weight curves in ``action``."""
    muscles, n = ctl.muscles_of(obj), ctl.n_of(obj)
    W = np.empty((len(muscles), n))
    for j, m in enumerate(muscles):
        for i in range(n):
            fc = fcurves.find(action, ctl.path(ctl.weight_prop(m, i + 1)), id_data=obj)
            assert fc is not None and len(fc.keyframe_points) == 1
            W[j, i] = fc.keyframe_points[0].co[1]
    return W


def test_from_motion_of_the_target_action_writes_synergy_curves_and_weights():
    scene, rig, obj, mocap, q = build_demo_scene(tol=0.01)
    quick(scene)
    planted = fcurves.active_action(obj)
    before = curves_snapshot(obj, planted)
    assert bpy.ops.synergist.from_motion() == {"FINISHED"}
    summary = ctl.get_result(obj)
    m = summary["motion"]
    print("from motion", m["r2_sim"], m["seconds"])
    assert summary["n"] == 2 and m["source"] == "action" and ctl.n_of(obj) == 2
    action = fcurves.active_action(obj)
    assert action.name == "T1 [motion] synergies" and action.name in summary["actions"]
    assert_same(before, curves_snapshot(obj, planted))  # the user's Action is untouched
    # The synergy curves: N of them, finite, in 0..1, from the dense C stored on the Action.
    C, rate, f0 = ctl.get_dense(action)
    assert C.shape == (2, q.shape[0]) and rate == 100.0 and f0 == 1.0
    frames = ctl.sample_frames(rate, C.shape[1], scene, f0)
    curves = [fcurves.find(action, ctl.path(ctl.synergy_prop(i + 1)), id_data=obj) for i in range(2)]
    assert all(fc is not None and len(fc.keyframe_points) >= 2 for fc in curves)
    assert fcurves.find(action, ctl.path(ctl.synergy_prop(3)), id_data=obj) is None
    sampled = np.stack([fcurves.evaluate(fc, frames) for fc in curves])
    assert np.all(np.isfinite(sampled)) and sampled.min() >= 0.0 and sampled.max() <= 1.0
    assert np.abs(sampled - C).max() <= scene.synergist.key_tolerance + 1e-3
    assert C.max(axis=1) == pytest.approx([1.0, 1.0])  # each c_i scaled to peak 1
    # The weights: muscles x N constant curves; divided by the scale, W's columns have unit norm.
    W = weights(obj, action)
    assert W.shape == (6, 2) and np.all(np.isfinite(W)) and W.min() >= 0.0
    W_unit = W / np.array(summary["scale"])[None, :]
    assert np.linalg.norm(W_unit, axis=0) == pytest.approx([1.0, 1.0], abs=1e-5)
    np.testing.assert_allclose(W_unit, summary["W_unit"], atol=1e-5)
    # The report: r^2 per DoF, static optimisation residuals, in the Text and the panel.
    assert set(m["r2_sim"]) == {"shoulder", "elbow", "wrist"} and all(np.isfinite(list(m["r2_sim"].values())))
    assert set(m["static_optimisation_residual_Nm"]) == {"shoulder", "elbow", "wrist"}
    text = bpy.data.texts[from_motion.REPORT_TEXT].as_string()
    assert "shoulder" in text and "residual" in text and json.loads(text[text.index("{"):])["n_synergies"] == 2
    assert from_motion.panel_line(summary).startswith("From motion: r² shoulder")
    # The scene's own simulation (the adapted arm is the scene's model now) reproduces the report.
    assert json.loads(scene.synergist_sim.adapted_desc)["muscle_curve"]["vmax"] == 10.0
    # Simulate starts from the state From Motion's forward simulation started from (issue 18 item 3)
    from synergist.addon.scene import simulate as simulate_scene

    st = m["initial_state"]
    assert st["input"] == "action:T1 mocap" and st["frame"] == 1.0 and st["rate_hz"] == 100.0
    np.testing.assert_allclose(simulate_scene.gather(scene).q0, st["q0_rad"])
    np.testing.assert_allclose(simulate_scene.gather(scene).qd0, st["qd0_rad_s"])
    from synergist.addon.scene.arms.thesis import simulate as thesis_sim

    far = np.asarray(st["q0_rad"]) + [0.0, 0.5, 0.0]  # a target edited since: started from itself
    assert thesis_sim.fitted_start(obj, mocap, 1.0, 100.0, far, np.zeros(3))[0] is far
    assert thesis_sim.fitted_start(obj, mocap, 2.0, 100.0, far - [0, 0.5, 0], np.zeros(3))[1].tolist() == [0, 0, 0]
    assert bpy.ops.synergist.simulate() == {"FINISHED"}
    r2 = dict(zip(("shoulder", "elbow", "wrist"), scene.synergist_sim.r2))
    print("simulate after from motion", r2, "report", m["r2_sim"], "low-passed targets", m["r2_sim_lowpass"])
    assert r2["shoulder"] > 0.95 and r2["elbow"] > 0.9
    for dof in ("shoulder", "elbow", "wrist"):  # the same target, arm, start and C (its reduced keys): one score
        assert r2[dof] == pytest.approx(m["r2_sim"][dof], abs=1e-4)


def test_from_motion_compares_w_with_the_emg_extraction(extracted):
    """On a scene whose controls came from EMG: W from motion against W from EMG, cosine per
    best-matched synergy, in the report."""
    from synergist.addon.scene import rig as demo_rig
    from synergist.demo import data as demo_data

    obj, result = extracted
    scene = bpy.context.scene
    W_emg = np.asarray(ctl.get_result(obj)["W"])
    rig = demo_rig.create_arm_rig("DemoArm", demo_data.segment_lengths())
    truth = demo_data.planted_W(), demo_data.planted_C("7m", np.random.default_rng(0))
    from synergist.demo import targets

    mocap = fcurves.new_action("T9 mocap")
    demo_rig.key_arm_angles(rig, mocap, targets.target_angles(*truth))
    scene.synergist.armature = rig
    scene.frame_start, scene.frame_end = 1, truth[1].shape[1]
    quick(scene)
    assert bpy.ops.synergist.from_motion() == {"FINISHED"}
    summary = ctl.get_result(obj)
    pairs = summary["motion"]["W_vs_emg_cosine"]
    assert len(pairs) == min(2, W_emg.shape[1])
    Wm = np.asarray(summary["W_unit"])
    We = W_emg / np.linalg.norm(W_emg, axis=0)
    for p in pairs:
        assert p["cosine"] == pytest.approx(float(Wm[:, p["motion"] - 1] @ We[:, p["emg"] - 1]), abs=1e-9)
    assert "cosine" in bpy.data.texts[from_motion.REPORT_TEXT].as_string()


def test_from_motion_of_imported_c3d_markers(empty_scene):
    """The markers of a real pitch (no EMG) imported as empties: From Motion reads their C3D
    through analysis.angles. The shared data must be there (a missing file fails, never skips)."""
    assert PITCH.is_file(), f"the shared pitch {PITCH} is not there"
    from synergist.addon.scene import mocap

    coll = mocap.import_c3d_markers(bpy.context, str(PITCH), "RESAMPLE", trial="pitch")
    quick(empty_scene, n=3)
    obj, result = from_motion.from_motion_scene(bpy.context)
    m = ctl.get_result(obj)["motion"]
    assert m["source"] == "markers" and m["input"] == coll["synergist_file"] and m["recording"]["side"] == "R"
    action = fcurves.active_action(obj)
    assert action.name == "pitch [motion] synergies" and ctl.n_of(obj) == 3
    C, rate, _ = ctl.get_dense(action)
    assert rate == from_motion.room("thesis").MARKERS_RATE_HZ and C.shape[0] == 3 and np.all(np.isfinite(C))
    W = weights(obj, action) / np.array(ctl.get_result(obj)["scale"])[None, :]
    assert np.linalg.norm(W, axis=0) == pytest.approx([1.0] * 3, abs=1e-5)


def _thesis_scene():
    scene, rig, obj, mocap, q = build_demo_scene(tol=0.01)
    quick(scene)
    return scene, obj


def _myoarm_scene():
    scene, rig, obj, act, clip, q = myoarm_clip_scene()
    quick(scene, n=2)
    return scene, obj


@pytest.mark.parametrize("arm", ["thesis", "myoarm"])
def test_cancelled_from_motion_changes_nothing(monkeypatch, fast_myoarm, arm):
    scene, obj = {"thesis": _thesis_scene, "myoarm": _myoarm_scene}[arm]()
    state = lambda: ({a.name for a in bpy.data.actions}, {t.name for t in bpy.data.texts},
                     scene.synergist_sim.adapted_desc, obj.get(ctl.RESULT_KEY), fcurves.active_action(obj).name,
                     ctl.muscles_of(obj))
    before = state()
    inp = from_motion.gather(bpy.context)
    compute_stops_when_cancelled(from_motion.compute, inp)
    cancel_while_running(monkeypatch, from_motion_op.SYNERGIST_OT_from_motion, from_motion.compute, join_s=20.0)
    assert state() == before


def test_from_motion_refuses_bad_input(empty_scene):
    with pytest.raises(RuntimeError, match="no joint-angle targets"):
        bpy.ops.synergist.from_motion()
    empty_scene.synergist_sim.motion_source = "MARKERS"
    with pytest.raises(RuntimeError, match="no C3D markers"):
        bpy.ops.synergist.from_motion()
    empty_scene.synergist_sim.model = "myoarm"
    with pytest.raises(RuntimeError, match="From Motion on MyoArm reads the rig's target Action"):
        bpy.ops.synergist.from_motion()
    empty_scene.synergist_sim.motion_source = "ACTION"
    with pytest.raises(RuntimeError, match="pick the armature"):
        bpy.ops.synergist.from_motion()


def test_synergies_panel_has_the_from_motion_button():
    from layout_recorder import draw_panel
    from synergist.panels.synergies_panel import SYNERGIST_PT_synergies

    scene, rig, obj, mocap, q = build_demo_scene(tol=0.01)
    rec = draw_panel(SYNERGIST_PT_synergies)
    assert {"synergist.extract", "synergist.from_motion"} <= set(rec.names("operator"))


def test_from_motion_on_myoarm_writes_its_synergies_and_simulate_replays_them(fast_myoarm):
    """MyoArm (issue 17): From Motion of the target Action's arm poses (ISB angles -> MyoArm's seven
    coordinates) on the model Simulate bakes; N by the rule (VAF, MyoArm's, at 91 %: the clip's VAF
    is 0.895 / 0.894 at N = 2 and 0.915 / 0.914 at N = 3 on bpy 4.2-5.0 / 5.2; 4.2, 4.5 and 5.0 agree to
    the last digit since the rig's vectors are read as float64), one weight curve per MyoArm muscle;
    Simulate then replays the clip (the elbow moves 130 deg in it, the wrist 50 deg)."""
    import time

    from synergist.addon.scene import simulate as simulate_scene
    from synergist.analysis import metrics

    scene, rig, planted, planted_act, clip, q_clip = myoarm_clip_scene()
    bpy.data.objects.remove(planted)  # From Motion makes the controls
    ex = scene.synergist
    ex.n_mode, ex.n_rule, ex.vaf_threshold, ex.restarts = "AUTO", "VAF", 0.91, 2
    scene.synergist_sim.motion_refine = True
    clip_keys = fcurves.keys_fingerprint(fcurves.all_fcurves(clip, rig))
    t0 = time.perf_counter()
    assert bpy.ops.synergist.from_motion() == {"FINISHED"}
    seconds = time.perf_counter() - t0
    obj = ctl.find_controls(bpy.context)
    summary = ctl.get_result(obj)
    m = summary["motion"]
    print("from motion (myoarm)", f"{seconds:.1f} s", {k: round(v, 3) for k, v in m["r2_sim"].items()})
    assert m["model"] == "myoarm" and m["source"] == "action" and m["input"] == "Action clip"
    assert fcurves.keys_fingerprint(fcurves.all_fcurves(clip, rig)) == clip_keys  # the target is untouched
    muscles = list(fast_myoarm.muscles)
    n = summary["n"]
    assert summary["rule"] == "vaf" and summary["vaf"][n - 1] >= 0.91 > summary["vaf"][n - 2]
    assert n == 3 and ctl.n_of(obj) == n and ctl.muscles_of(obj) == muscles, summary["vaf"]
    action = fcurves.active_action(obj)
    assert action.name == "clip [motion] synergies"
    C, rate, f0 = ctl.get_dense(action)
    assert C.shape == (n, q_clip.shape[0]) and rate == 100.0 and f0 == 1.0
    assert np.all(np.isfinite(C)) and C.max(axis=1) == pytest.approx([1.0] * n)
    W = weights(obj, action)
    assert W.shape == (len(muscles), n) and W.min() >= 0.0
    np.testing.assert_allclose(W / np.array(summary["scale"])[None, :], summary["W_unit"], atol=1e-5)
    # refinement weighs the DoF that move: the elbow and wrist flexion (the shoulder's elevation stays put)
    assert m["recording"]["refine_weights"] == {"shoulder_elv": 0.0, "elbow_flexion": 1.0, "flexion": 0.1}
    assert set(m["r2_sim"]) == set(fast_myoarm.dofs)
    assert "elbow_flexion" in bpy.data.texts[from_motion.REPORT_TEXT].as_string()
    # Simulate (MyoArm, from its reference pose, on the rig's thorax) replays the clip.
    _, out = simulate_scene.simulate_scene(scene)
    r2 = dict(zip(fast_myoarm.dofs, metrics.r2(out.q, q_clip, axis=0)))
    print("simulate after from motion (myoarm)", {k: round(float(v), 3) for k, v in r2.items()})
    # both from MyoArm's reference pose; Simulate reads the reduced c_i keys (tolerance 0.01), the report the
    # dense C. Measured (elbow / wrist flexion): Simulate 0.994 / 0.971 (bpy 4.2, 4.5, 5.0), 0.988 / 0.993 (5.2);
    # the refinement's three starts (addon.scene.arms.myoarm.from_motion.REFINE_STARTS) keep it there
    assert r2["elbow_flexion"] > 0.95 and r2["flexion"] > 0.6
    for dof in ("elbow_flexion", "flexion"):
        assert r2[dof] == pytest.approx(m["r2_sim"][dof], abs=0.02)

