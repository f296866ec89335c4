"""The shared upper-limb EMG trial through the panel's Simulate -> Optimise gives the command line's
r^2 (issue 18, item 6, real bpy; the thesis arm).

The command line: ``extract TRIAL --n 2`` then ``optimise --targets TRIAL --synergies S.json
--muscle-map m5=none,m6=none --no-adapt`` (the trial has no forearm EMG: the wrist muscles get no
drive). Its inputs are the ISB thesis targets of the trial's markers (shoulder elevation, elbow and
wrist flexion, ``workflows.experiment.load_inputs``) and the synergies with W's model rows scaled to
unit norm (``workflows.drive``). The Blender scene is given the same inputs (``load_inputs`` on the
same files): those angles baked at every frame of a 100 fps scene onto the demo arm's hinges (so the
rig's hinge angle is the ISB angle, not a rig's re-measurement of it), the controls keyed at every
frame with the drive's W and C, the command line's default arm as the scene's arm, its key step
(10 samples) and its settings; then the panel's Simulate and Optimise run and their r^2 per DoF
are compared with the command line's: Simulate and Optimise's "before" to 1e-6; Optimise's result
within 1e-3 on shoulder and elbow (the test says why it is not 1e-6), and exactly (1e-6) the result of
``optimise --blend`` on the saved scene (the command line on Blender's own float32 keys). The keys are
written as the optimiser's (up to 1.13, each c_i's range raised to its c_max_i: no clip).
"""

import json
from pathlib import Path

import bpy
import numpy as np
import pytest

from synergist import cli, defaults
from synergist.addon.bridge import fcurves
from synergist.addon.scene import armature, controls as ctl, optimise as optimise_scene, rig as demo_rig
from synergist.addon.scene import simulate as simulate_scene
from synergist.sim.thesis import description as D
from synergist.workflows import experiment

TRIAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real" / "markers_analogs.c3d"
MAP = "m5=none,m6=none"
MAX_ITER = defaults.OPTIMISE["max_iter"]  # both sides: the command line's default (both converge in 27-31)


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    if not TRIAL.is_file():
        pytest.fail(f"{TRIAL}: the shared upper-limb trial is missing")
    out = tmp_path_factory.mktemp("emg_trial")
    assert cli.main(["extract", str(TRIAL), "--n", "2", "--out", str(out)]) == 0
    syn = out / "synergies.json"
    assert cli.main(["optimise", "--targets", str(TRIAL), "--synergies", str(syn), "--muscle-map", MAP,
                     "--no-adapt", "--max-iter", str(MAX_ITER), "--out", str(out / "optimise.json")]) == 0
    return syn, json.loads((out / "optimise.json").read_text())


def _scene(syn):
    """The Blender scene with the command line's inputs (module doc)."""
    inp = experiment.load_inputs(str(TRIAL), synergies=str(syn), muscle_map=MAP)
    drv, q = inp.drive, inp.q
    T = q.shape[0]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = int(drv.rate_hz), 1.0
    scene.frame_start, scene.frame_end = 1, T
    frames = 1.0 + np.arange(T)
    rig = demo_rig.create_arm_rig("Arm", {"upper_arm": 0.3, "forearm": 0.27, "hand": 0.08})
    target = fcurves.new_action("markers_analogs ISB")
    fcurves.assign(rig, target)
    armature.bake_angles(armature.bone_map(rig), target, frames, q)
    rows = [j for j, m in enumerate(D.MUSCLES) if drv.muscles[m]]  # m5, m6: none (no drive), as MAP
    muscles = [drv.muscles[D.MUSCLES[j]] for j in rows]
    k = np.maximum(1.0, drv.C.max(axis=1))  # Blender's c_i hold 0..1: c_i / k_i, W_i k_i (a = W c the same)
    W, C = drv.W[rows] * k, drv.C / k[:, None]
    obj = ctl.ensure_controls(bpy.context, "Trial", muscles, W.shape[1], W)
    act = ctl.trial_action(obj, "markers_analogs", "box")
    fcurves.assign(obj, act)
    for i in range(W.shape[1]):
        ctl.set_coefficient_keys(obj, act, i + 1, frames, C[i])
        for j, m in enumerate(muscles):
            ctl.set_weight_keys(obj, act, m, i + 1, [1.0], [W[j, i]])
    s = scene.synergist_sim
    scene.synergist.armature, scene.synergist.controls = rig, obj
    for m in D.MUSCLES:
        setattr(s, f"emg_{m}", drv.muscles[m] or "none")
    s.target_action = target
    s.adapted_desc = json.dumps(D.default_description())  # the command line's arm (no --desc)
    s.opt_key_step = 10  # the command line's --key-step default
    s.opt_max_iter = MAX_ITER
    return scene, drv, k


def test_panel_simulate_then_optimise_equals_the_command_line_on_the_emg_trial(cli_run, tmp_path):
    syn, rep = cli_run
    scene, drv, k = _scene(syn)
    s = scene.synergist_sim
    blend = tmp_path / "trial.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True)
    simulate_scene.simulate_scene(scene)
    simulated = dict(zip(D.DOFS, s.r2))
    inp = optimise_scene.gather(scene)
    assert inp.target_idx.size == rep["n_targets"] == drv.C.shape[1]
    res = optimise_scene.compute(inp)
    optimise_scene.apply(scene, inp, res, undo=False)
    cli_before = rep["table_4_2"][0]
    cli_after = rep["keyframes"]["r2_after"]
    print("CLI    before", {d: round(cli_before[d], 6) for d in D.DOFS}, "after", {d: round(v, 6) for d, v in cli_after.items()})
    print("panel  simulate", {d: round(v, 6) for d, v in simulated.items()},
          "optimise before", [round(v, 6) for v in s.opt_r2_before], "after", [round(v, 6) for v in s.opt_r2_after])
    print("optimiser's own after", {d: round(v, 6) for d, v in res.r2_targets_after.items()},
          "largest key", res.key_values.max(axis=1), "Simulate after apply", [round(v, 6) for v in s.r2])
    cli_keys = np.asarray(rep["keyframes"]["key_values"]) / k[:, None]
    print("largest key difference", np.abs(res.key_values - cli_keys).max(), "iterations", res.iterations,
          rep["keyframes"]["iterations"], "gap after", {d: round(s.opt_r2_after[j] - cli_after[d], 6)
                                                        for j, d in enumerate(D.DOFS)})
    # the same inputs (to Blender's float32) and the same problem: Simulate and Optimise's start are the CLI's
    assert res.objective_before == pytest.approx(rep["keyframes"]["objective_before"], rel=1e-6)
    for j, d in enumerate(D.DOFS):
        assert simulated[d] == pytest.approx(cli_before[d], rel=1e-6, abs=1e-6), d
        assert s.opt_r2_before[j] == pytest.approx(cli_before[d], rel=1e-6, abs=1e-6), d
    # The same C as the optimiser's: its keys (up to 1.13) written as they are, within each c_i's range
    # 0..c_max_i (raised from 0..1), so the panel's "after" is the optimiser's own and Simulate's on
    # the written F-curves (their float32 aside).
    obj = bpy.data.objects[inp.sim.controls_name]
    act = fcurves.active_action(obj)
    assert res.key_values.max() > 1.1
    for i in range(res.key_values.shape[0]):
        _, written = fcurves.read_keys(fcurves.find(act, ctl.path(ctl.synergy_prop(i + 1)), id_data=obj))
        np.testing.assert_allclose(written, res.key_values[i], rtol=1e-6, atol=1e-7)
        assert ctl.synergy_max(obj, i + 1) >= res.key_values[i].max()
    for j, d in enumerate(D.DOFS):
        assert s.opt_r2_after[j] == pytest.approx(res.r2_targets_after[d], abs=1e-6), d
        assert s.r2[j] == pytest.approx(s.opt_r2_after[j], abs=1e-4), d
    before, after = list(s.opt_r2_before), list(s.opt_r2_after)
    # The command line on the saved scene (Blender's float32 keys, W and targets) reaches the same
    # after (it opens the file: the scene's data above is gone from here on).
    out = tmp_path / "blend.json"
    assert cli.main(["optimise", "--blend", str(blend), "--out", str(out)]) == 0
    blend_kf = json.loads(out.read_text())["keyframes"]
    for j, d in enumerate(D.DOFS):
        assert blend_kf["r2_after"][d] == pytest.approx(after[j], abs=1e-6), d
    # Against ``optimise --targets`` (float64 inputs) the result is not 1e-6: Blender's float32 F-curves
    # (W 1e-8, C and keys 5e-8, targets 1.6e-7 rad apart) take the solver on its own path. It stopped
    # 0.019-0.047 r^2 from the command line's while the passive wrist (m5, m6 without drive) was matched
    # and ftol was 1e-3; the command line itself moved 0.044 between NumPy 1.26 and 2.3. Matching only
    # the driven joints (the wrist is not: a note says so) with ftol 1e-4 (defaults.OPTIMISE), the
    # measured (shoulder, elbow) gap is -1.3e-4, -7e-5 on bpy 4.2.23, 4.5.4 and 5.0.1 (NumPy 1.26) and
    # +1.1e-5, -1.2e-5 on 5.2.3 (NumPy 2.3).
    for j, d in enumerate(D.DOFS[:2]):
        assert after[j] > before[j] + 0.15, d  # Optimise improves, as on the command line
        assert after[j] == pytest.approx(cli_after[d], abs=1e-3), d
