"""MyoArm behind the arm interface: MjSpec edits, simulation, the moving trunk (sim/myoarm)."""

import copy

import mujoco
import mujoco.rollout
import numpy as np
import pytest

from synergist.errors import SynergistError
from synergist.sim import arm as models
from synergist.sim.myoarm import base as Ba
from synergist.sim.myoarm import simulate as MS
from synergist.sim.myoarm import spec as Sp

FAST = Sp.Options(girdle="locked", hand_muscles="none", timestep_s=0.005)
Q0 = np.array([0.3, 0.6, 0.2, 1.0, 0.3, 0.0, 0.0])


@pytest.fixture(scope="module")
def fast():
    return Sp.build(FAST)[0]


@pytest.fixture(scope="module")
def full():
    return Sp.build(Sp.Options())[0]  # locked fingers, coupled girdle, wrist muscles kept, base


def test_spec_edits(fast, full):
    names = lambda m, kind, n: {mujoco.mj_id2name(m, kind, i) for i in range(n)}  # noqa: E731
    jf = names(full, mujoco.mjtObj.mjOBJ_JOINT, full.njnt)
    assert {Sp.JOINT[d] for d in Sp.DOFS} <= jf and set(Sp.GIRDLE_JOINTS) <= jf and set(Sp.BASE_DOFS) <= jf
    assert not {"mcp2_flexion_r", "cmc_flexion", "md5_flexion_r"} & jf  # fingers locked
    af = MS.info(full).muscle_names
    assert "FDS2" in af and "EDC3" in af and not any(a.startswith(("RI", "LU_RB", "UI_UB", "OP")) for a in af)
    assert full.neq == 11 and full.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    jq = names(fast, mujoco.mjtObj.mjOBJ_JOINT, fast.njnt)
    assert not set(Sp.GIRDLE_JOINTS) & jq and fast.neq == 1  # only shoulder1_r2 = -elv_angle left
    assert "FDS2" not in MS.info(fast).muscle_names and len(MS.info(fast).muscle_names) == 32
    assert fast.opt.timestep == 0.005 and fast.nq == 7 + 1 + 6  # 7 arm DoF, shoulder1_r2, base
    with pytest.raises(SynergistError, match="girdle"):
        Sp.Options(girdle="free").check()


def test_published_muscles_untouched(fast, full):
    """The edits keep every remaining muscle's published parameters."""
    ref = Sp.build(Sp.Options(lock_fingers=False, contacts=True, base=False))[0]
    ia, ib = MS.info(ref), MS.info(fast)
    assert len(ia.muscle_names) == 63
    for name in ib.muscle_names:
        a, b = ref.actuator(name).id, fast.actuator(name).id
        np.testing.assert_array_equal(ref.actuator_gainprm[a], fast.actuator_gainprm[b])
        np.testing.assert_array_equal(ref.actuator_lengthrange[a], fast.actuator_lengthrange[b])
    assert ref.actuator_gainprm[ref.actuator("DELT1").id, 2] == pytest.approx(1051.85, abs=0.01)


def test_simulate_is_a_zero_order_hold_rollout(fast):
    inf = MS.info(fast)
    rng = np.random.default_rng(0)
    u = rng.uniform(0, 0.3, (31, len(inf.muscles)))
    res = MS.simulate(fast, u, 100.0, Q0)
    assert res.q.shape == (31, 7) and np.all(np.isfinite(res.q))
    np.testing.assert_allclose(res.q[0], Q0)
    # the same throw by hand: settled activations, controls held over 2 physics steps per sample
    data = mujoco.MjData(fast)
    state0 = MS.initial_state(fast, Q0, act0=u[:1])
    ctrl = np.zeros((1, 60, fast.nu))
    ctrl[0, :, inf.muscles] = np.repeat(u[:-1], 2, axis=0).T
    out, _ = mujoco.rollout.rollout(fast, data, state0, ctrl)
    np.testing.assert_allclose(res.q[1:], out[0, 1::2][:, 1 + inf.qadr], atol=1e-12)
    qb = MS.simulate_batch(fast, np.stack([u, u * 0.5]), 100.0, Q0)
    np.testing.assert_allclose(qb[0], res.q, atol=1e-12)
    assert np.abs(qb[1] - qb[0]).max() > 1e-3
    with pytest.raises(SynergistError, match="excitations"):
        MS.simulate(fast, u[:, :5], 100.0, Q0)
    with pytest.raises(SynergistError, match="outside"):
        MS.simulate(fast, u + 2.0, 100.0, Q0)


def test_coupled_girdle_starts_on_its_constraints(full):
    inf = MS.info(full)
    data = mujoco.MjData(full)
    mujoco.mj_setState(full, data, MS.initial_state(full, Q0)[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(full, data)
    eq_rows = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    assert eq_rows.sum() == 11 and np.abs(data.efc_pos[eq_rows]).max() < 1e-9
    assert data.qpos[full.joint("shoulder1_r2_r").qposadr[0]] == pytest.approx(-Q0[0])
    assert len(inf.couplings) == 11


def test_base_acceleration_acts_on_the_arm(fast):
    """Accelerating the trunk upwards at a is, for the arm, gravity g + a (Einstein's elevator)."""
    inf = MS.info(fast)
    T, a_up = 41, 4.905
    t = np.arange(T) / 100.0
    qpos = np.zeros((T, 6))
    qpos[:, 2] = 0.5 * a_up * t ** 2
    qvel, qacc = np.zeros((T, 6)), np.zeros((T, 6))
    qvel[:, 2], qacc[:, 2] = a_up * t, a_up
    moving = Ba.BaseTrajectory(100.0, qpos, qvel, qacc)
    u = np.full((T, len(inf.muscles)), 0.05)
    q_lift = MS.simulate(fast, u, 100.0, Q0, base=moving).q
    heavy = copy.copy(fast)
    heavy.opt.gravity[2] = -(9.81 + a_up)
    q_heavy = MS.simulate(heavy, u, 100.0, Q0).q
    q_still = MS.simulate(fast, u, 100.0, Q0).q
    assert np.abs(q_still - q_heavy).max() > 0.01  # the extra load matters ...
    assert np.abs(q_lift - q_heavy).max() < 0.02 * np.abs(q_still - q_heavy).max()  # ... and the lift is it
    states = MS.run(fast, u[None], 100.0, Q0, base=moving, full_state=True)[0][0]
    np.testing.assert_allclose(states[:, 1 + inf.base_qadr], moving.qpos, atol=1e-3)  # m, Euler lag


def test_thorax_pose_to_base_and_back(fast):
    from scipy.spatial.transform import Rotation

    T = 60
    t = np.arange(T) / 100.0
    yaw, tilt = 1.2 * t, 0.3 * np.sin(3 * t)
    R = Rotation.from_euler("ZX", np.c_[yaw, tilt]).as_matrix() @ Sp.THORAX_AXES0
    ij = Sp.base_point(fast)
    origin = np.c_[0.5 + t, 2.0 - 0.2 * t, ij[2] + 0.1 * t]
    b = Ba.from_thorax(origin, R, 100.0, ij, cutoff_hz=None)
    for k in (0, 30, 59):
        p, Rb = Ba.pose(b, k)
        np.testing.assert_allclose(Rb @ Sp.THORAX_AXES0, R[k], atol=1e-9)
        np.testing.assert_allclose(p + ij - (origin[k] - np.r_[origin[0, :2], 0] + np.r_[ij[:2], 0]), 0, atol=1e-9)
    np.testing.assert_allclose(b.qvel[10:50, 3], 1.2, atol=1e-6)  # yaw rate (rad/s)
    # on the compiled model: the torso takes the recorded orientation and IJ the recorded place
    inf = MS.info(fast)
    data = mujoco.MjData(fast)
    data.qpos[inf.base_qadr] = b.qpos[45]
    mujoco.mj_kinematics(fast, data)
    np.testing.assert_allclose(data.xmat[fast.body("torso").id].reshape(3, 3), R[45], atol=1e-9)
    shift = np.r_[ij[:2] - origin[0, :2], 0.0]  # the trial starts above the model's IJ
    rest = mujoco.MjData(fast)
    mujoco.mj_kinematics(fast, rest)
    cl = fast.body("clavicle_r").id
    ij_now = data.xpos[cl] + data.xmat[cl].reshape(3, 3) @ rest.xmat[cl].reshape(3, 3).T @ (ij - rest.xpos[cl])
    np.testing.assert_allclose(ij_now, origin[45] + shift, atol=1e-9)
    with pytest.raises(SynergistError, match="NaN"):
        Ba.from_thorax(origin * np.nan, R, 100.0, ij)


def test_load_model_interface(fast):
    arm = models.load_arm("myoarm", **{"girdle": "locked", "hand_muscles": "none", "timestep_s": 0.005})
    assert arm.model is fast and arm.dofs == Sp.DOFS and arm.summary()["model"] == "myoarm"
    thesis = models.load_arm("thesis")
    assert thesis.dofs == ("shoulder", "elbow", "wrist") and thesis.muscles[0] == "m1"
    u = np.full((11, 6), 0.1)
    assert thesis.simulate(u).q.shape == (11, 3)
    assert thesis.published()["m1"]["F0_N"] == pytest.approx(1142.6)
    assert arm.published()["DELT1"]["F0_N"] == pytest.approx(1051.85, abs=0.01)
    with pytest.raises(SynergistError, match="choose one of"):
        models.load_arm("opensim")
    with pytest.raises(SynergistError, match="myoarm"):
        models.load_arm("myoarm", fingers=True)
    # the thesis arm rides on a moving trunk too (sim/base.py; tests/core/test_trunk.py)
    lift = Ba.BaseTrajectory(100.0, np.c_[np.zeros((11, 2)), 2.0 * (np.arange(11) / 100.0) ** 2, np.zeros((11, 3))],
                             np.c_[np.zeros((11, 2)), 4.0 * np.arange(11) / 100.0, np.zeros((11, 3))],
                             np.c_[np.zeros((11, 2)), np.full(11, 4.0), np.zeros((11, 3))])
    q_lift = thesis.simulate(u, base=lift).q
    assert q_lift.shape == (11, 3) and np.abs(q_lift - thesis.simulate(u).q).max() > 1e-4
