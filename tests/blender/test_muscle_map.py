"""The Simulation panel's m1..m6 <- EMG muscle map offers ``none`` (issue 18 item 6): a model
muscle with no EMG gets no drive, a zero excitation, as the command line's ``--muscle-map
m6=none`` (workflows.drive.model_rows), and Simulate / Optimise honour it (real bpy)."""

import bpy
import numpy as np
import pytest

from synergist.addon.bridge import fcurves
from synergist.addon.scene import controls as ctl, optimise as optimise_scene, rig as demo_rig
from synergist.addon.scene import simulate as simulate_scene
from synergist.demo import data as demo_data, targets as demo_targets
from synergist.errors import SynergistError
from synergist.sim.thesis import simulate as sim
from synergist.workflows import drive

FIVE = demo_data.MUSCLES[:5]  # the controls hold no WrstE: the arm's m6 has no EMG


def _scene_without_wrst_e():
    """The demo arm keyed from the planted synergies' angles (2 s at 100 Hz) and a controls
    object whose muscles lack WrstE (m6's EMG)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = 100
    W = demo_data.planted_W()
    C = demo_data.planted_C("7m", np.random.default_rng(0))
    rig = demo_rig.create_arm_rig("DemoArm", demo_data.segment_lengths())
    demo_rig.key_arm_angles(rig, fcurves.new_action("T1 mocap"), demo_targets.target_angles(W, C))
    scene.synergist.armature = rig
    obj = ctl.ensure_controls(bpy.context, "Demo", FIVE, W.shape[1], W[:5])
    act = ctl.trial_action(obj, "T1", "7m")
    fcurves.assign(obj, act)
    T = C.shape[1]
    frames = 1.0 + np.arange(T)
    idx = np.arange(0, T, 10)
    for i in range(C.shape[0]):
        ctl.set_coefficient_keys(obj, act, i + 1, frames[idx], C[i, idx])
        for j, m in enumerate(FIVE):
            ctl.set_weight_keys(obj, act, m, i + 1, [1.0], [W[j, i]])
    scene.frame_start, scene.frame_end = 1, T
    return scene, rig, obj, W


def test_none_muscle_gets_no_drive_in_simulate_and_optimise(registered):
    scene, rig, obj, W = _scene_without_wrst_e()
    s = scene.synergist_sim
    # WrstE mapped but absent: a one-line refusal that offers none
    with pytest.raises(SynergistError, match="no weights for muscle 'WrstE'.*map m6 to none"):
        simulate_scene.gather(scene)
    with pytest.raises(RuntimeError, match="map m6 to none"):
        bpy.ops.synergist.simulate()
    for text in ("none", "None", " NONE "):
        s.emg_m6 = text
        inp = simulate_scene.gather(scene)
        assert np.all(inp.W[:, 5, :] == 0.0)
    a = sim.activations_from_synergies(inp.W, inp.C)
    assert np.all(a[:, 5] == 0.0) and np.all(a[:, :5].max(axis=0) > 0.05)
    # the same rows as the command line's m6=none
    W6, used = drive.model_rows(W[:5], FIVE, drive.parse_muscle_map("m6=none"))
    assert used["m6"] is None
    np.testing.assert_allclose(inp.W[0], W6, atol=1e-9)
    # Simulate runs, and m6 off really changes the arm: with m6 <- the wrist flexor instead the wrist differs
    assert bpy.ops.synergist.simulate() == {"FINISHED"} and s.has_result
    q_none = simulate_scene.compute(inp).q
    s.emg_m6 = "WrstF"
    q_mapped = simulate_scene.compute(simulate_scene.gather(scene)).q
    assert np.max(np.abs(q_mapped[:, 2] - q_none[:, 2])) > 0.05
    # Optimise starts from the same simulation inputs: m6 stays without drive
    s.emg_m6 = "none"
    opt = optimise_scene.gather(scene)
    assert np.all(opt.sim.W[:, 5, :] == 0.0)
    # From Motion fits all six muscles: it says so instead of fitting synergies Simulate would not use
    from synergist.addon.scene import from_motion

    with pytest.raises(SynergistError, match="m6 mapped to none.*m6 <- WrstE"):
        from_motion.gather(bpy.context)


def test_panel_says_none_is_allowed(registered):
    from layout_recorder import draw_panel
    from synergist.panels import simulation_panel as P

    scene, rig, obj, W = _scene_without_wrst_e()
    rec = draw_panel(P.SYNERGIST_PT_simulation)
    texts = [c[2].get("text", "") for c in rec.calls if c[0] == "label"]
    assert any("none: no drive" in t for t in texts), texts
    assert "none" in type(scene.synergist_sim).bl_rna.properties["emg_m6"].description
