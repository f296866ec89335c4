"""MyoArm onto the rig (real bpy, issue 12 item 4): a Mixamo-like T-pose rig and the demo rig get
a baked 3D arm; the baked elbow flexion (evaluated world matrices) matches the simulated one,
no bone outside the arm is touched, and the muscle paths are drawn."""

import math

import bpy
import numpy as np
import pytest

from synergist.addon.bridge import fcurves
from synergist.addon.scene import arm_pose, armature, rig as demo_rig, simulate as simulate_scene
from synergist.addon.scene.arms.myoarm import simulate as simulate_myoarm
from synergist.sim import rig_pose as RP

from planted_controls import key_planted_controls
from rigs import make_mixamo

T = 80  # frames at 100 fps: 0.8 s


def _controls():
    # demo muscles DeltA, DeltP, Bic, TrpLg, WrstF, WrstE; synergy 1 = biceps + anterior deltoid
    W = np.array([[0.6, 0.1], [0.0, 0.3], [1.0, 0.0], [0.05, 0.4], [0.3, 0.0], [0.0, 0.3]])
    t = np.linspace(0, 1, T)
    C = np.stack([0.9 * np.clip(np.sin(np.pi * t) * 1.3, 0, 1), 0.2 + 0.2 * t])
    return key_planted_controls(W, C, np.arange(0, T, 4).tolist() + [T - 1])


def _myoarm_scene(scene):
    """``scene`` at 100 fps, frames 1..T, a Mixamo rig and keyed controls, the MyoArm model:
    (rig, controls, its Action)."""
    scene.render.fps, scene.render.fps_base = 100, 1.0
    scene.frame_start, scene.frame_end = 1, T
    rig = make_mixamo()
    controls, act = _controls()
    scene.synergist.armature, scene.synergist.controls = rig, controls
    scene.synergist_sim.model = "myoarm"
    return rig, controls, act


def _channels(rig, action, bones, frames):
    """{bone: T x k} of every channel of ``bones`` in ``action`` (fcurve values at frames)."""
    out = {}
    for fc in fcurves.all_fcurves(action, rig):
        b = fc.data_path.split('"')[1] if fc.data_path.startswith("pose.bones") else ""
        if b in bones:
            out[(fc.data_path, fc.array_index)] = fcurves.evaluate(fc, frames)
    return out


@pytest.mark.parametrize("which", ["mixamo", "demo"])
def test_myoarm_bakes_a_3d_arm(empty_scene, which):
    scene = empty_scene
    scene.render.fps, scene.render.fps_base = 100, 1.0
    scene.frame_start, scene.frame_end = 1, T
    if which == "mixamo":
        rig = make_mixamo()
    else:
        rig = demo_rig.create_arm_rig("Demo arm", {"upper_arm": 0.3, "forearm": 0.27, "hand": 0.08},
                                      collection=scene.collection)
    # the user's animation (target): spine/left arm keys on the Mixamo rig, must survive
    user = fcurves.new_action("user anim")
    fcurves.assign(rig, user)
    others = [b.name for b in rig.data.bones]
    if which == "mixamo":
        for bone, comp, val in (("mixamorig:Spine1", 1, 0.2), ("mixamorig:LeftArm", 3, -0.4)):
            for i in range(4):
                fc = fcurves.ensure(user, f'pose.bones["{bone}"].rotation_quaternion', i, id_data=rig)
                fcurves.write_keys(fc, [1.0, float(T)], [1.0, 0.95] if i == 0 else [0.0, val if i == comp else 0.0])
    controls, _ = _controls()
    s = scene.synergist
    s.armature, s.controls = rig, controls
    sim = scene.synergist_sim
    sim.model, sim.muscle_paths = "myoarm", True
    frames = np.arange(1, T + 1, dtype=float)
    ab = armature.detect_arm(rig)
    drv = set(arm_pose.driven(ab).values())
    others = [n for n in others if n not in drv]
    keep = [n for n in others if not any(a.name in drv for a in rig.data.bones[n].parent_recursive)]
    before = _channels(rig, user, others, frames)
    ev_before = arm_pose.evaluated_pose(bpy.context, rig, keep, frames[::8])
    user_fp = fcurves.keys_fingerprint(fcurves.all_fcurves(user, rig))

    action, out = simulate_scene.simulate_scene(scene)

    assert action.name == f"{rig.name} Synergist sim" and fcurves.active_action(rig) == action
    assert action["synergist_model"] == "myoarm"
    assert ("T-pose" if which == "mixamo" else "arms down") in action["synergist_rest_pose"]
    assert out.report["driven"] > 10  # the map drove muscles from the six channels
    # no bone outside the arm is touched: channels equal, evaluated poses equal, user's Action intact
    after = _channels(rig, action, others, frames)
    assert set(after) == set(before)
    for k in before:
        np.testing.assert_allclose(after[k], before[k], atol=1e-7, err_msg=str(k))
    ev_after = arm_pose.evaluated_pose(bpy.context, rig, keep, frames[::8])
    for n in keep:
        np.testing.assert_allclose(ev_after[n], ev_before[n], atol=1e-6, err_msg=n)
    assert fcurves.keys_fingerprint(fcurves.all_fcurves(user, rig)) == user_fp
    keyed = {fc.data_path.split('"')[1] for fc in fcurves.all_fcurves(action, rig)} - set(others)
    assert keyed == drv  # clavicle (Mixamo), upper arm, forearm, hand: full rotations
    # the baked elbow flexion, from the evaluated world matrices, is the simulated one
    q_elbow = np.degrees(out.q[:, 3])
    assert np.ptp(q_elbow) > 20, "the planted synergies must move the elbow"
    dg = bpy.context.evaluated_depsgraph_get()
    long_axis = []
    for f in frames:
        scene.frame_set(int(f))
        ev = rig.evaluated_get(dg)
        u = (ev.matrix_world @ ev.pose.bones[ab.upper_arm].matrix).to_3x3().col[1]
        v = (ev.matrix_world @ ev.pose.bones[ab.forearm].matrix).to_3x3().col[1]
        long_axis.append(math.degrees(u.angle(v)))
    rest = arm_pose.rest_arm(rig, ab)
    isb = arm_pose.measured_angles(bpy.context, rig, ab, rest, frames)
    d_long = np.max(np.abs(np.array(long_axis) - q_elbow))
    d_isb = np.max(np.abs(np.degrees(isb["elbow_flexion"]) - q_elbow))
    # the shoulder: the model's own humerus-thorax rotation (independent kinematics here)
    import mujoco
    from synergist.sim.myoarm import simulate as MS

    model = simulate_myoarm.arm().model
    data = mujoco.MjData(model)
    want_elv = []
    for qk in out.q:
        mujoco.mj_setState(model, data, MS.initial_state(model, q0=qk)[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
        mujoco.mj_kinematics(model, data)
        R = data.xmat[model.body("torso").id].reshape(3, 3).T @ data.xmat[model.body("humerus_r").id].reshape(3, 3)
        want_elv.append(np.degrees(RP.shoulder_angles(R[None])["shoulder_elevation"][0]))
    d_elv = np.max(np.abs(np.degrees(isb["shoulder_elevation"]) - np.array(want_elv)))
    print(f"{which}: max |baked - simulated| elbow flexion: long axes {d_long:.4f}, ISB {d_isb:.4f}; "
          f"elevation {d_elv:.4f} deg; range {q_elbow.min():.1f}-{q_elbow.max():.1f} deg; "
          f"compute {out.seconds:.2f} s (rollout {out.sim_seconds * 1000:.0f} ms)")
    assert d_long < 1.0 and d_isb < 1.0 and d_elv < 1.0
    # the clavicle follows MyoArm's shoulder girdle (Mixamo has one)
    if which == "mixamo":
        L = out.local["clavicle"]
        assert np.degrees(np.arccos(np.clip((np.trace(L, axis1=1, axis2=2) - 1) / 2, -1, 1))).max() > 0.5
    # muscle paths: one keyed curve per muscle, in their own collection, moving with the arm
    coll = bpy.data.collections[simulate_myoarm.paths_collection_name(rig.name)]
    assert len(coll.objects) == len(simulate_myoarm.arm().muscles)
    obj = next(o for o in coll.objects if o.name.endswith(" BIClong"))
    scene.frame_set(1)
    p1 = np.array(obj.evaluated_get(dg).data.splines[0].points[-1].co[:3])
    k = int(np.argmax(q_elbow)) + 1
    scene.frame_set(k)
    pk = np.array(obj.evaluated_get(dg).data.splines[0].points[-1].co[:3])
    assert np.linalg.norm(pk - p1) > 0.02  # the biceps insertion travels with the forearm
    # ...and stays on the rig's forearm: within 5 cm of the forearm bone (armature space)
    for f in (1, k, T):
        scene.frame_set(f)
        ev = rig.evaluated_get(dg)
        fb = ev.pose.bones[ab.forearm]
        a_, b_ = np.array(fb.head), np.array(fb.tail)
        p = np.array(obj.evaluated_get(dg).data.splines[0].points[-1].co[:3])
        s_ = np.clip((p - a_) @ (b_ - a_) / ((b_ - a_) @ (b_ - a_)), 0, 1)
        dist = np.linalg.norm(p - (a_ + s_ * (b_ - a_)))
        print(f"frame {f}: biceps insertion {dist * 100:.1f} cm from the forearm bone (at {s_:.2f} of it)")
        assert dist < 0.05
    # toggled off: the paths go away on the next bake
    sim.muscle_paths = False
    simulate_scene.simulate_scene(scene)
    assert simulate_myoarm.paths_collection_name(rig.name) not in bpy.data.collections


def test_gravity_follows_the_rigs_thorax(empty_scene):
    """The arm rides on the rig's thorax: turning the character about the vertical changes
    nothing, laying it on its back changes how gravity pulls the arm."""
    scene = empty_scene
    rig, _, _ = _myoarm_scene(scene)
    q = {}
    for name, rot in (("upright", (0.0, 0.0, 0.0)), ("turned", (0.0, 0.0, 2.0)), ("lying", (-math.pi / 2, 0.0, 0.0))):
        rig.rotation_euler = rot
        bpy.context.view_layer.update()
        q[name] = np.degrees(simulate_scene.simulate_scene(scene)[1].q)
    print(f"turned {np.max(np.abs(q['turned'] - q['upright'])):.3f} deg, lying {np.max(np.abs(q['lying'][:, :4] - q['upright'][:, :4])):.1f} deg")
    assert np.max(np.abs(q["turned"] - q["upright"])) < 0.5
    assert np.max(np.abs(q["lying"][:, :4] - q["upright"][:, :4])) > 5.0


def test_myoarm_through_the_operator_and_live_mode(empty_scene):
    from synergist.addon.scene import controls as ctl, live

    scene = empty_scene
    rig, controls, act = _myoarm_scene(scene)
    assert bpy.ops.synergist.simulate() == {"FINISHED"}
    action = scene.synergist_sim.sim_action
    path = 'pose.bones["mixamorig:RightForeArm"].rotation_quaternion'
    before = fcurves.read_keys(fcurves.find(action, path, 1, id_data=rig))[1].copy()
    live.enable(scene)
    try:
        c1 = fcurves.find(act, ctl.path(ctl.synergy_prop(1)), id_data=controls)
        for kp in c1.keyframe_points:
            kp.co.y *= 0.3  # much less biceps: the elbow flexes less
        c1.update()
        ms = live.update_now(scene)
        assert ms is not None and live.last_error() == ""
    finally:
        live.disable()
    after = fcurves.read_keys(fcurves.find(scene.synergist_sim.sim_action, path, 1, id_data=rig))[1]
    assert np.max(np.abs(after - before)) > 0.05


def test_optimise_with_myoarm_recovers_the_keyed_arm(empty_scene):
    """Optimise with the MyoArm model: the target is MyoArm's own bake of the planted curves
    (keyed every 5 frames), the controls start from halved c_1 keys; the optimiser brings the
    simulated shoulder elevation and elbow flexion back to the keyed ones, through the
    operator, with a backup of the previous curves, undoable, and the 7-DoF report on the
    controls' Action."""
    import json

    from synergist.addon.scene import backups, controls as ctl, optimise

    scene = empty_scene
    rig, controls, act = _myoarm_scene(scene)
    target_sim, _ = simulate_scene.simulate_scene(scene)
    target = fcurves.new_action("arm keys")  # the animator's keys: the baked poses every 5 frames
    ab = armature.detect_arm(rig)
    for fc in fcurves.all_fcurves(target_sim, rig):
        f, v = fcurves.read_keys(fc)
        keep = (np.arange(f.size) % 5 == 0) | (np.arange(f.size) == f.size - 1)
        fcurves.write_keys(fcurves.ensure(target, fc.data_path, fc.array_index, id_data=rig), f[keep], v[keep])
    sim = scene.synergist_sim
    sim.target_action = target
    sim.opt_max_iter = 6
    c1 = fcurves.find(act, ctl.path(ctl.synergy_prop(1)), id_data=controls)
    f1, v1 = fcurves.read_keys(c1)
    c1 = ctl.set_coefficient_keys(controls, act, 1, f1, 0.5 * v1)  # the whole curve halved (handles too)
    frames = np.arange(1, T + 1, dtype=float)
    c1_start = fcurves.evaluate(c1, frames)
    start = fcurves.keys_fingerprint(fcurves.all_fcurves(act, controls))
    inp = optimise.gather(scene)
    assert inp.kind == "myoarm" and len(inp.target_angles) == 7 and inp.target_idx.size == 17
    from synergist.sim.myoarm import targets as Tg

    q_t, _ = Tg.coordinates(simulate_myoarm.arm().model, inp.target_angles)
    assert bpy.ops.synergist.optimise() == {"FINISHED"}
    rep = json.loads(act[optimise.REPORT_KEY])
    rows = {r["dof"]: r for r in rep["table"]}
    print({d: (round(r["r2_before"], 3), round(r["r2_after"], 3)) for d, r in rows.items()}, rep["seconds"])
    assert set(rows) == {"elv_angle", "shoulder_elv", "shoulder_rot", "elbow_flexion", "pro_sup", "flexion",
                         "deviation"}
    # the planted curves swing the elbow through 130 deg and turn the forearm 90 deg while the upper arm
    # hangs (elevation spans 0.2 deg: its r^2 says nothing); halving c_1 lost the elbow (r^2 < 0)
    assert np.degrees(np.ptp(q_t[:, 3])) > 90 and rows["elbow_flexion"]["r2_before"] < 0
    assert rows["elbow_flexion"]["r2_after"] > 0.98  # measured 1.000
    assert rows["pro_sup"]["r2_after"] > 0.9 > rows["pro_sup"]["r2_before"]  # measured -0.02 -> 0.999
    assert rep["seed"] == 0 and rep["passive_dofs"] == []  # the demo channels include wrist flexors/extensors
    assert sim.opt_has_result and sim.opt_r2_after[1] == pytest.approx(rows["elbow_flexion"]["r2_after"])
    assert np.max(np.abs(fcurves.evaluate(c1, frames) - c1_start)) > 0.05  # the keys moved
    found = backups.backups(act.name)
    assert found and fcurves.keys_fingerprint(fcurves.all_fcurves(found[0], controls)) == start
    assert fcurves.active_action(rig) in (sim.sim_action, target)  # re-simulated and baked
    assert scene.synergist_sim.sim_action.name == f"{rig.name} Synergist sim"
    # the animator nudges one key and optimises again: a warm start (no march, the last solve's
    # Jacobian), fewer throws, the fit kept
    assert rep["start"] == "march"
    f1, v1 = fcurves.read_keys(c1)
    v1[len(v1) // 2] = min(1.0, v1[len(v1) // 2] + 0.05)
    c1 = ctl.set_coefficient_keys(controls, act, 1, f1, v1)
    assert bpy.ops.synergist.optimise() == {"FINISHED"}
    rep2 = json.loads(act[optimise.REPORT_KEY])
    rows2 = {r["dof"]: r for r in rep2["table"]}
    print("warm", rep2["seconds"], rep2["rollouts"], "cold", rep["seconds"], rep["rollouts"], rep2["message"])
    assert rep2["start"] == "warm" and "warm start" in rep2["message"], rep2["message"]
    assert rep2["rollouts"] < 0.5 * rep["rollouts"]
    assert rows2["elbow_flexion"]["r2_after"] > 0.98
    # a large edit (a key moved by more than WARM_EDIT) starts cold again, with the march
    from synergist.addon.scene.arms.myoarm import optimise as opt_myoarm

    f1, v1 = fcurves.read_keys(c1)
    v1[1] = v1[1] + opt_myoarm.WARM_EDIT + 0.1 if v1[1] < 0.5 else v1[1] - opt_myoarm.WARM_EDIT - 0.1
    ctl.set_coefficient_keys(controls, act, 1, f1, v1)
    assert opt_myoarm.warm_start(act.name, optimise.gather(scene).key_values) is None
    assert opt_myoarm.warm_start(act.name, np.asarray(optimise.gather(scene).key_values) * 0 + 5) is None


def test_adapt_with_myoarm_fits_the_muscle_groups_and_simulate_uses_them(empty_scene):
    """Adapt with MyoArm: the target is the bake of an arm whose elbow flexors are 1.6 x the
    published F0; from the published muscles Adapt brings the elbow back (bounded scalings,
    stored as JSON), Simulate then uses the adapted arm, Reset returns to the published."""
    import json

    from synergist.addon.scene import adapt
    from synergist.addon.scene.arms.myoarm import adapt as adapt_myoarm

    scene = empty_scene
    rig, controls, act = _myoarm_scene(scene)
    sim = scene.synergist_sim
    published, _ = simulate_scene.simulate_scene(scene)
    q_pub = simulate_scene.simulate_scene(scene)[1].q
    sim.myoarm_scalings = json.dumps({"elbow_flexors": [1.6, 1.0]})
    strong_action, strong = simulate_scene.simulate_scene(scene)
    assert np.degrees(np.max(np.abs(strong.q[:, 3] - q_pub[:, 3]))) > 5  # the stronger flexors show
    target = fcurves.new_action("strong arm keys")
    for fc in fcurves.all_fcurves(strong_action, rig):
        f, v = fcurves.read_keys(fc)
        keep = (np.arange(f.size) % 4 == 0) | (np.arange(f.size) == f.size - 1)
        fcurves.write_keys(fcurves.ensure(target, fc.data_path, fc.array_index, id_data=rig), f[keep], v[keep])
    assert bpy.ops.synergist.adapt_reset() == {"FINISHED"} and sim.myoarm_scalings == ""
    sim.target_action = target
    inp = adapt.gather(scene)
    assert inp.kind == "myoarm" and inp.target_idx.size == 21
    assert bpy.ops.synergist.adapt() == {"FINISHED"}
    fitted = json.loads(sim.myoarm_scalings)
    rep = json.loads(sim.sim_action[adapt_myoarm.REPORT_KEY])
    print({g: [round(x, 3) for x in v] for g, v in fitted.items()}, {d: (round(rep["r2_before"][d], 3),
          round(rep["r2_after"][d], 3)) for d in rep["r2_after"]})
    # 15 groups x 2 scalings against one moving elbow are not identifiable (weaker triceps flex it
    # as well as stronger flexors): the fit, not the truth, is what can be asserted
    assert rep["cost_after"] < rep["cost_before"]  # measured 1.83 -> 1.37
    assert rep["r2_after"]["elbow_flexion"] > rep["r2_before"]["elbow_flexion"] + 0.3  # measured 0.28 -> 0.82
    assert all(0.5 <= f <= 2.0 and 0.8 <= lo <= 1.2 for f, lo in fitted.values())
    assert max(abs(f - 1) for f, _ in fitted.values()) > 0.1
    groups = {g["group"]: g for g in rep["parameters"]["groups"]}
    m = groups["elbow_flexors"]["muscles"][0]
    assert m["F0_N_fitted"] == pytest.approx(fitted["elbow_flexors"][0] * m["F0_N_published"])
    assert sim.adapt_r2_after[1] == pytest.approx(rep["r2_after"]["elbow_flexion"])
    # Simulate uses the adapted arm; Reset goes back to the published one
    q_ad = simulate_scene.simulate_scene(scene)[1].q
    assert np.max(np.abs(q_ad[:, 3] - q_pub[:, 3])) > np.radians(2)
    assert bpy.ops.synergist.adapt_reset() == {"FINISHED"} and sim.myoarm_scalings == ""
    np.testing.assert_allclose(simulate_scene.simulate_scene(scene)[1].q, q_pub, atol=1e-9)
    sim.myoarm_scalings = json.dumps({"elbow_flexors": [5.0, 1.0]})
    from synergist.errors import SynergistError

    with pytest.raises(SynergistError, match="outside F0 x"):
        simulate_scene.simulate_scene(scene)


def _paths_frame_by_frame(model, qpos_t, rest, muscles, chest_arm):
    """The muscle paths by their definition, one frame and one muscle at a time (what
    ``simulate_myoarm._kinematics`` computes for all frames at once): the tendon's wrap points
    at the frame's pose, the base's motion undone, onto the rig's humerus scale and thorax
    (and its posed chest), pulley points left out, shorter paths padded with their last point."""
    import mujoco

    from synergist.sim.myoarm import spec as Sp

    A0 = Sp.THORAX_AXES0
    torso, hum, ulna = (model.body(n).id for n in (Sp.BASE_BODY, "humerus_r", "ulna_r"))
    data = mujoco.MjData(model)
    data.qpos[:] = simulate_myoarm._rest_qpos(model, rest, data)
    mujoco.mj_kinematics(model, data)
    gh0, x0, X0 = data.xpos[hum].copy(), data.xpos[torso].copy(), data.xmat[torso].reshape(3, 3).copy()
    b = rest.bones["humerus"]
    M = rest.frames["thorax"] @ A0.T * (np.linalg.norm(b.tail - b.head) / np.linalg.norm(data.xpos[ulna] - gh0))
    raw = {m: [] for m in muscles}
    for t in range(qpos_t.shape[0]):
        data.qpos[:] = qpos_t[t]
        mujoco.mj_fwdPosition(model, data)
        Xb = data.xmat[torso].reshape(3, 3) @ X0.T
        pts = (data.wrap_xpos.reshape(-1, 3) - data.xpos[torso]) @ Xb + x0
        obj = data.wrap_obj.reshape(-1)
        for m in muscles:
            tid = model.actuator_trnid[model.actuator(m).id, 0]
            adr, n = data.ten_wrapadr[tid], data.ten_wrapnum[tid]
            p = (pts[adr:adr + n][obj[adr:adr + n] != -2] - gh0) @ M.T + b.head
            if chest_arm is not None:
                Ct = simulate_myoarm._orth(chest_arm[t][None, :3, :3])[0] @ rest.frames["thorax_bone"].T
                p = (p - rest.chest[0]) @ Ct.T + chest_arm[t][:3, 3]
            raw[m].append(p)
    K = {m: max(len(p) for p in seq) for m, seq in raw.items()}
    return {m: np.stack([np.vstack([p, np.repeat(p[-1:], K[m] - len(p), axis=0)]) for p in seq])
            for m, seq in raw.items()}


def test_muscle_paths_of_all_frames_at_once_equal_the_frame_by_frame_definition(empty_scene, monkeypatch):
    """Simulate's muscle paths (all frames and muscles at once, issue 20's profile: 54 % of a
    2 s MyoArm Simulate frame by frame) equal the per-frame definition to 1e-12, on and off
    the rig's posed chest, and the rig's poses are those without paths."""
    scene = empty_scene
    _myoarm_scene(scene)
    scene.synergist_sim.muscle_paths = True
    seen = {}
    kin = simulate_myoarm._kinematics

    def spy(*args, **kw):
        seen["args"], seen["kw"] = args, kw
        return kin(*args, **kw)

    monkeypatch.setattr(simulate_myoarm, "_kinematics", spy)
    simulate_scene.simulate_scene(scene)
    model, qpos_t, rest, want, muscles, chest = seen["args"]
    assert want and chest is not None and qpos_t.shape[0] == T and len(muscles) > 20
    rng = np.random.default_rng(0)  # poses away from the simulated ones too: paths whose wraps switch on and off
    lo, hi = model.jnt_range[:, 0], model.jnt_range[:, 1]
    q_rand = qpos_t.copy()
    for j in range(model.njnt):
        if model.jnt_limited[j] and model.jnt_type[j] in (2, 3):
            q_rand[:, model.jnt_qposadr[j]] = rng.uniform(lo[j], hi[j], T)
    for q in (qpos_t, q_rand):
        for ch in (chest, None):
            D, paths, R = kin(model, q, rest, True, muscles, chest_arm=ch)
            ref = _paths_frame_by_frame(model, q, rest, muscles, ch)
            assert set(paths) == set(ref)
            for m in ref:
                assert paths[m].shape == ref[m].shape, m
                assert np.abs(paths[m] - ref[m]).max() < 1e-12, m
            D0, none, R0 = kin(model, q, rest, False, muscles)
            assert none is None and np.array_equal(D, D0) and np.array_equal(R, R0)
    # the random poses do switch wraps on and off: some muscle's point count changes between frames
    import mujoco
    d = mujoco.MjData(model)
    tids = [model.actuator_trnid[model.actuator(m).id, 0] for m in muscles]
    counts = []
    for t in range(T):
        d.qpos[:] = q_rand[t]
        mujoco.mj_fwdPosition(model, d)
        counts.append(d.ten_wrapnum[tids].copy())
    assert (np.ptp(np.array(counts), axis=0) > 0).any()


def test_posing_the_rig_leaves_the_models_rollout_data_alone(empty_scene):
    """The rig's rest pose is computed on an MjData of its own: posing a rig (a rest-pose cache
    miss, e.g. after Simulate gathered a new rest) must not reset the model's first MjData,
    which rollouts step (a live update's resumed throw starts from its state)."""
    import mujoco

    from synergist.sim.myoarm import simulate as MS

    scene = empty_scene
    _myoarm_scene(scene)
    out = simulate_scene.simulate_scene(scene)[1]
    inp = simulate_scene.gather(scene)  # a new RestArm: the rest-pose cache misses
    model = simulate_myoarm.arm_of(inp).model
    data0 = MS.info(model).data(1)[0]
    mujoco.mj_setState(model, data0, out.run.states[T // 2], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    before = (data0.qpos.copy(), data0.qvel.copy(), data0.act.copy(), data0.time)
    D, _, R = simulate_myoarm._kinematics(model, out.run.states[:, 1:1 + model.nq], inp.rest, False, [])
    after = (data0.qpos, data0.qvel, data0.act, data0.time)
    assert all(np.array_equal(a, b) for a, b in zip(before[:3], after[:3])) and before[3] == after[3]
    assert np.allclose(D, out.poses[0], atol=1e-12) and np.allclose(R, out.poses[1], atol=1e-12)
