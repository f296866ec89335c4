"""The arm description, MJCF model, muscle curves vs sim/thesis/muscle.py's documentation, export."""

import json
import math

import mujoco
import mujoco.rollout
import numpy as np
import pytest

from synergist.errors import SynergistError
from synergist.sim.thesis import description as D
from synergist.sim.thesis import model as Mo
from synergist.sim.thesis import muscle as M
from synergist.sim.thesis import simulate as S


@pytest.fixture(scope="module")
def desc():
    return D.default_description()


@pytest.fixture(scope="module")
def arm(desc):
    return Mo.build_model(desc)


def test_description_is_plain_json_and_scaled(desc):
    assert json.loads(json.dumps(desc)) == desc
    segs = {s["name"]: s for s in desc["segments"]}
    # de Leva 1996 males: mass fractions and lengths scaled by stature
    assert segs["upper_arm"]["mass_kg"] == pytest.approx(0.0271 * 72.4)
    assert segs["hand"]["mass_kg"] == pytest.approx(0.0061 * 72.4)
    assert segs["forearm"]["length_m"] == pytest.approx(0.2689 * 1.769 / 1.741)
    tall = D.default_description(height_m=1.9, mass_kg=90.0)
    assert tall["segments"][0]["length_m"] / segs["upper_arm"]["length_m"] == pytest.approx(1.9 / 1.769)
    custom = D.default_description(segment_lengths_m={"forearm": 0.3})
    assert custom["segments"][1]["length_m"] == 0.3


def test_holzbaur_parameters(desc):
    expected = {"m1": (1142.6, 0.0976), "m2": (259.9, 0.1367), "m3": (624.3, 0.1157),
                "m4": (798.5, 0.134), "m5": (74.0, 0.0628), "m6": (93.2, 0.0622)}
    for m in desc["muscles"]:
        assert (m["F0_N"], m["l_o_m"]) == expected[m["name"]]
        assert m["l_mr_m"] == m["l_o_m"]  # thesis: initial rest length = optimal length
        assert m["emg"] == D.MUSCLE_EMG[m["name"]]
    # antagonist pairs: flexors r > 0, extensors r < 0, on their DoF
    for flexor, extensor, dof in (("m1", "m2", "shoulder"), ("m3", "m4", "elbow"), ("m5", "m6", "wrist")):
        assert D.muscle(desc, flexor)["r_m"] > 0 > D.muscle(desc, extensor)["r_m"]
        assert D.muscles_on(desc, dof) == [flexor, extensor]


def test_model_structure_and_flags(arm, desc):
    assert (arm.njnt, arm.nu, arm.na, arm.ntendon) == (3, 6, 6, 6)
    assert arm.opt.timestep == 0.001
    assert arm.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert arm.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    for i, m in enumerate(desc["muscles"]):
        assert arm.actuator_gainprm[i, 2] == m["F0_N"]
        assert arm.actuator_dyntype[i] == mujoco.mjtDyn.mjDYN_MUSCLE
        assert arm.wrap_prm[arm.tendon_adr[i]] == -m["r_m"]  # fixed tendon coefficient = -r
    np.testing.assert_allclose(arm.body_mass[1:], [s["mass_kg"] for s in desc["segments"]])


def _pose(arm, q, qd=(0, 0, 0), act=0.0):
    d = mujoco.MjData(arm)
    d.qpos[:] = q
    d.qvel[:] = qd
    d.act[:] = act
    mujoco.mj_forward(arm, d)
    return d


def test_normalised_length_at_rest_angle(desc):
    # l_mr != l_o on purpose: the rest angle must give l = l_mr / l_o
    d2 = json.loads(json.dumps(desc))
    for m, ratio in zip(d2["muscles"], (0.85, 1.1, 0.9, 1.2, 0.8, 1.05)):
        m["l_mr_m"] = ratio * m["l_o_m"]
    arm2 = Mo.build_model(d2)
    q_r = [D.dof(d2, n)["rest_angle_rad"] for n in D.DOFS]
    data = _pose(arm2, q_r)
    rng = d2["muscle_curve"]["range"]
    for i, m in enumerate(d2["muscles"]):
        lr = arm2.actuator_lengthrange[i]
        assert (lr[1] - lr[0]) / (rng[1] - rng[0]) == pytest.approx(m["l_o_m"])  # L_opt = l_o
        assert M.normalised_length(data.actuator_length[i], lr, rng) == pytest.approx(m["l_mr_m"] / m["l_o_m"])
        # away from q_r the fibre length follows Eq 4.5
        q = np.array(q_r)
        q[D.DOFS.index(m["dof"])] += 0.4
        data_q = _pose(arm2, q)
        l_norm = M.normalised_length(data_q.actuator_length[i], lr, rng)
        assert l_norm * m["l_o_m"] == pytest.approx(M.fiber_length(q[D.DOFS.index(m["dof"])], m["l_mr_m"], m["r_m"],
                                                                     q_r[D.DOFS.index(m["dof"])]))
    # with l_mr = l_o at q_r, an active muscle at rest and at zero speed gives exactly -act F0
    data = _pose(Mo.build_model(desc), [D.dof(desc, n)["rest_angle_rad"] for n in D.DOFS], act=0.6)
    np.testing.assert_allclose(data.actuator_force, [-0.6 * m["F0_N"] for m in desc["muscles"]], rtol=1e-12)


@pytest.mark.parametrize("q, qd, act", [
    ((1.2, 1.4, 0.5), (0.0, 0.0, 0.0), 0.3),    # rest pose, isometric
    ((0.2, 2.3, -0.6), (0.0, 0.0, 0.0), 0.8),   # far from rest: passive forces on
    ((1.5, 0.6, 0.9), (2.0, -3.0, 5.0), 0.5),   # moving: shortening / lengthening
    ((0.9, 1.0, 0.2), (-8.0, 12.0, -20.0), 1.0),  # fast: FV at its limits
])
def test_forces_match_documented_hill_model(arm, desc, q, qd, act):
    data = _pose(arm, q, qd, act)
    curve, rng = desc["muscle_curve"], desc["muscle_curve"]["range"]
    passive_seen = False
    for i, m in enumerate(desc["muscles"]):
        lr = arm.actuator_lengthrange[i]
        l = float(M.normalised_length(data.actuator_length[i], lr, rng))
        V = data.actuator_velocity[i] / (m["l_o_m"] * curve["vmax"])
        j = D.DOFS.index(m["dof"])
        assert data.actuator_velocity[i] == pytest.approx(-m["r_m"] * qd[j])  # Eq 4.6
        tension = float(M.hill_force(act, l, V, m["F0_N"], curve))
        assert -data.actuator_force[i] == pytest.approx(tension, rel=1e-9, abs=1e-9)
        prm = arm.actuator_gainprm[i, :9]
        gain = mujoco.mju_muscleGain(data.actuator_length[i], data.actuator_velocity[i], lr, arm.actuator_acc0[i], prm)
        bias = mujoco.mju_muscleBias(data.actuator_length[i], lr, arm.actuator_acc0[i], prm)
        assert gain * act + bias == pytest.approx(data.actuator_force[i], rel=1e-12, abs=1e-12)
        passive_seen |= float(M.force_passive(l)) > 0
    # Eq 4.7: joint torque = sum of tension x r of the joint's muscles (gravity excluded)
    for j, dof in enumerate(D.DOFS):
        torque = sum(-data.actuator_force[i] * D.muscle(desc, n)["r_m"]
                     for i, n in enumerate(D.MUSCLES) if D.muscle(desc, n)["dof"] == dof)
        assert data.qfrc_actuator[j] == pytest.approx(torque)
    if q == (0.2, 2.3, -0.6):
        assert passive_seen


def test_curve_shapes():
    assert M.force_length([1.0, 0.5, 1.6, 0.4, 1.7]).tolist() == [1.0, 0.0, 0.0, 0.0, 0.0]
    assert M.force_length(0.75) == pytest.approx(0.5)
    assert M.force_velocity([-1.0, 0.0, 0.2, 1.0]).tolist() == pytest.approx([0.0, 1.0, 1.2, 1.2])
    assert M.force_passive([0.9, 1.0]).tolist() == [0.0, 0.0]
    assert M.force_passive(1.3) == pytest.approx(1.3 * 0.5)


def test_activation_dynamics_match_documentation(arm, desc):
    data = mujoco.MjData(arm)
    data.qpos[:] = [1.0, 1.0, 0.0]
    data.act[:] = [0.1, 0.6, 0.3, 0.9, 0.0, 0.5]
    data.ctrl[:] = [0.8, 0.2, 0.3, 0.1, 1.0, 0.9]
    mujoco.mj_forward(arm, data)
    expected = M.activation_rate(data.ctrl, data.act, desc["muscles"][0]["tau_act_s"], desc["muscles"][0]["tau_deact_s"])
    np.testing.assert_allclose(data.act_dot, expected, rtol=1e-9, atol=1e-12)


def test_export_loads_with_mujoco(tmp_path, arm, desc):
    path = Mo.export_mjcf(desc, tmp_path / "arm.xml")
    text = path.read_text()
    assert text.startswith('<mujoco model="synergist_arm">') and "(mujoco.MjSpec)" in text  # MjSpec.to_xml()
    loaded = mujoco.MjModel.from_xml_path(str(path))
    assert (loaded.nu, loaded.njnt, loaded.ntendon) == (arm.nu, arm.njnt, arm.ntendon)
    # MuJoCo's XML writer keeps 6 significant digits: the file reloads within 1e-5 relative
    for name in ("actuator_gainprm", "actuator_biasprm", "actuator_lengthrange", "wrap_prm", "body_inertia",
                 "body_mass", "body_pos", "jnt_range", "dof_damping", "actuator_dynprm", "key_qpos"):
        np.testing.assert_allclose(getattr(loaded, name), getattr(arm, name), rtol=1e-5, atol=1e-9, err_msg=name)
    assert loaded.opt.timestep == arm.opt.timestep and loaded.opt.disableflags == arm.opt.disableflags
    # the explicit lengthranges are kept by MuJoCo on reload (never recomputed)
    assert np.all(loaded.actuator_lengthrange[:, 1] > loaded.actuator_lengthrange[:, 0])


def test_spec_model_equals_its_exported_mjcf_when_reloaded(desc):
    """Build from data (MjSpec), export (to_xml), reload: the same simulation to 1e-5 rad."""
    arm = Mo.build_model(desc)
    again = mujoco.MjModel.from_xml_string(Mo.to_mjcf(desc))
    a = np.full((120, 6), 0.2)
    a[:, ::2] = 0.5
    q1 = S.simulate(arm, a, q0=[0.9, 1.0, -0.3]).q
    q2 = S.simulate(again, a, q0=[0.9, 1.0, -0.3]).q
    np.testing.assert_allclose(q1, q2, atol=1e-5)


def test_set_parameters_equals_recompiling(desc):
    d2 = json.loads(json.dumps(desc))
    D.muscle(d2, "m3").update(F0_N=700.0, l_mr_m=0.11, r_m=0.04)
    D.dof(d2, "elbow")["rest_angle_rad"] = 1.1
    fresh = Mo.build_model(d2)
    patched = Mo.set_parameters(Mo.build_model(desc), d2)
    for name in ("actuator_gainprm", "actuator_biasprm", "actuator_lengthrange", "wrap_prm"):
        np.testing.assert_allclose(getattr(patched, name), getattr(fresh, name), rtol=1e-14, atol=1e-15)


def test_kinematic_dof_follows_its_trajectory(desc):
    d2 = D.add_kinematic_dof(desc, "abduction", segment="upper_arm", axis=(1, 0, 0))
    arm2 = Mo.build_model(d2)
    assert arm2.njnt == 4 and arm2.nu == 8  # + position and velocity servo
    T = 150
    t = np.arange(T) / 100.0
    traj = 0.6 * np.sin(2 * np.pi * 0.7 * t)
    res = S.simulate(arm2, np.full((T, 6), 0.05), kinematic={"abduction": traj})
    data = mujoco.MjData(arm2)
    assert res.q.shape == (T, 3)
    # replay to read the abduction angle: compare at the end with a direct rollout
    qadr = arm2.jnt_qposadr[mujoco.mj_name2id(arm2, mujoco.mjtObj.mjOBJ_JOINT, "abduction")]
    info = S.model_info(arm2)
    controls, start = S._controls(arm2, info, np.full((1, T, 6), 0.05), 10, {"abduction": traj}, 1, 100.0)
    state0 = S._initial_state(arm2, info, None, None, np.full((1, 6), 0.05), start, 1)
    out, _ = mujoco.rollout.rollout(arm2, data, state0, controls)
    abd = np.concatenate([[state0[0, 1 + qadr]], out[0, 9::10, 1 + qadr]])
    assert np.max(np.abs(abd - traj)) < math.radians(1.0)
    with pytest.raises(SynergistError, match="abduction"):
        S.simulate(arm2, np.full((T, 6), 0.05))


def test_bad_descriptions_raise():
    with pytest.raises(SynergistError, match="height_m"):
        D.default_description(height_m=-1)
    with pytest.raises(SynergistError, match="segment"):
        D.default_description(segment_lengths_m={"shin": 0.4})
    d = D.default_description()
    D.muscle(d, "m2")["F0_N"] = 0.0
    with pytest.raises(SynergistError, match="m2"):
        Mo.build_model(d)
    d = D.default_description()
    D.muscle(d, "m5")["r_m"] = float("nan")
    with pytest.raises(SynergistError, match="m5"):
        Mo.to_mjcf(d)
