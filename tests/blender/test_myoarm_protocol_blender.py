"""MyoArm's protocol choice in the panel (issue 18, item 6, real bpy): "Thesis protocol" prescribes
elv_angle, shoulder_rot, pro_sup and deviation from the target Action (the command line's
``--myoarm protocol=thesis``) in Simulate and Optimise; "All 7 DoF" drives every DoF by the muscles."""

import json

import numpy as np
import pytest

from synergist.addon.bridge import fcurves
from synergist.addon.scene import controls as ctl, optimise, simulate as simulate_scene
from synergist.addon.scene.arms.myoarm import simulate as simulate_myoarm

from test_myoarm_rig import _myoarm_scene

PRESCRIBED = ("elv_angle", "shoulder_rot", "pro_sup", "deviation")


def keyed_bake(scene, rig, every):
    """A new Action "arm keys": MyoArm's Simulate of the scene as it is, keyed every ``every``
    frames and on the last (the animator's poses)."""
    target_sim, _ = simulate_scene.simulate_scene(scene)
    target = fcurves.new_action("arm keys")
    for fc in fcurves.all_fcurves(target_sim, rig):
        f, v = fcurves.read_keys(fc)
        keep = (np.arange(f.size) % every == 0) | (np.arange(f.size) == f.size - 1)
        fcurves.write_keys(fcurves.ensure(target, fc.data_path, fc.array_index, id_data=rig), f[keep], v[keep])
    return target


def _scene(scene):
    """A 0.4 s MyoArm clip whose target is MyoArm's own bake of other controls (c_1 doubled, c_2
    halved), keyed every 4 frames."""
    rig, obj, act = _myoarm_scene(scene)
    scene.frame_end = 40
    curves = [fcurves.find(act, ctl.path(ctl.synergy_prop(i)), id_data=obj) for i in (1, 2)]
    saved = [fcurves.read_keys(fc)[1].copy() for fc in curves]
    for fc, k in zip(curves, (2.0, 0.5)):
        for kp in fc.keyframe_points:
            kp.co.y = min(1.0, kp.co.y * k)
        fc.update()
    target = keyed_bake(scene, rig, every=4)
    for fc, v in zip(curves, saved):
        for kp, y in zip(fc.keyframe_points, v):
            kp.co.y = y
        fc.update()
    scene.synergist_sim.target_action = target
    return rig, obj, act


def test_thesis_protocol_prescribes_four_dof_from_the_target_in_simulate_and_optimise(empty_scene):
    scene = empty_scene
    rig, obj, act = _scene(scene)
    s = scene.synergist_sim
    assert s.myoarm_protocol == "ALL"
    _, all7 = simulate_scene.simulate_scene(scene)
    s.myoarm_protocol = "THESIS"
    inp = simulate_scene.gather(scene)
    assert inp.kinematic == PRESCRIBED and inp.prescribed_angles is not None
    sim_action, thesis = simulate_scene.simulate_scene(scene)
    print("r2 all 7:", {d: round(v, 3) for d, v in all7.r2.items()})
    print("r2 thesis protocol:", {d: round(v, 3) for d, v in thesis.r2.items()})
    scored = json.loads(sim_action[simulate_myoarm.R2_KEY])
    assert scored == pytest.approx(thesis.r2)
    from synergist.sim.myoarm import spec as Sp, targets as Tg

    q_target, _ = Tg.coordinates(simulate_myoarm.arm().model, inp.target_angles)
    err = {name: np.degrees(np.abs(out.q - q_target)).max(axis=0) for name, out in (("all", all7), ("thesis", thesis))}
    print("max error (deg) all 7:", np.round(err["all"], 2), "thesis protocol:", np.round(err["thesis"], 2))
    for d in PRESCRIBED:  # they follow the target's arm pose, whatever the muscles do
        j = Sp.DOFS.index(d)
        assert err["thesis"][j] < 2.0 and err["thesis"][j] < err["all"][j], d  # low-passed at 10 Hz
    # Optimise: the prescribed DoF weigh 0 (nothing to fit), the three others are optimised
    s.opt_max_iter = 1
    inp = optimise.gather(scene)
    res = optimise.compute(inp)
    assert all(res.weights[d] == 0.0 for d in PRESCRIBED)
    assert res.r2_before == pytest.approx({d: thesis.r2[d] for d in res.r2_before})  # the Simulate just shown
    optimise.apply(scene, inp, res, undo=False)
    rows = {r["dof"]: r for r in json.loads(act[optimise.REPORT_KEY])["table"]}
    assert {d for d, r in rows.items() if r["weight"] == 0.0} >= set(PRESCRIBED)


def test_thesis_protocol_without_a_target_is_a_one_line_refusal(empty_scene):
    from synergist.errors import SynergistError

    scene = empty_scene
    rig, obj, act = _myoarm_scene(scene)
    scene.frame_end = 20
    s = scene.synergist_sim
    s.myoarm_protocol = "THESIS"
    fcurves.assign(rig, None)
    with pytest.raises(SynergistError, match="thesis protocol prescribes .* pick one") as err:
        simulate_scene.gather(scene)
    assert "\n" not in str(err.value)
