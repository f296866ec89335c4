"""The thesis arm on a moving trunk (settings.base; sim/base.py, sim/thesis/model.py, sim/thesis/simulate.py)."""

import copy
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from synergist.errors import SynergistError
from synergist.sim import base as SB
from synergist.sim.thesis import description as D
from synergist.sim.thesis import model as Mo
from synergist.sim import arm as models
from synergist.sim.thesis import simulate as S

PITCH = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real-throws" / \
    "000870_003252_74_195_002_FF_808.c3d"


@pytest.fixture(scope="module")
def fixed():
    return Mo.build_model(D.default_description())


@pytest.fixture(scope="module")
def riding():
    return Mo.build_model(D.with_base(D.default_description()))


def trajectory(qpos, rate_hz=100.0):
    t = np.arange(qpos.shape[0]) / rate_hz
    s = CubicSpline(t, qpos, axis=0)
    return SB.BaseTrajectory(rate_hz, qpos, s(t, 1), s(t, 2))


def test_base_off_leaves_the_model_unchanged(fixed):
    desc = D.default_description()
    off = copy.deepcopy(desc)
    off["settings"]["base"] = False
    assert "base" not in desc["settings"]  # the default description is the thesis's, untouched
    assert Mo.to_mjcf(off) == Mo.to_mjcf(desc) and "thorax" not in Mo.to_mjcf(desc)
    m_off = Mo.build_model(off)
    assert (m_off.nq, m_off.nv, m_off.nu, m_off.nbody) == (3, 3, 6, 4)
    u = np.clip(0.2 + 0.1 * np.sin(np.arange(60)[:, None] / 7.0 + np.arange(6)), 0, 1)
    assert np.array_equal(S.simulate(m_off, u).q, S.simulate(fixed, u).q)
    assert S.model_info(fixed)["base"] is None


def test_riding_model_layout(riding):
    names = [mujoco.mj_id2name(riding, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in range(riding.nu)]
    assert names == list(D.MUSCLES) + list(SB.BASE_DOFS)  # muscles keep their actuator ids
    assert riding.body("upper_arm").parentid == riding.body("thorax").id
    info = S.model_info(riding)
    assert list(info["base"]["qadr"]) == list(range(6)) and list(info["qadr"] - 1) == [6, 7, 8]
    # at rest the arm is where the fixed-trunk arm is
    ref = Mo.build_model(D.default_description())
    d, d0 = mujoco.MjData(riding), mujoco.MjData(ref)
    mujoco.mj_resetDataKeyframe(riding, d, 0)
    mujoco.mj_resetDataKeyframe(ref, d0, 0)
    mujoco.mj_kinematics(riding, d)
    mujoco.mj_kinematics(ref, d0)
    np.testing.assert_allclose(d.xpos[riding.body("hand").id], d0.xpos[ref.body("hand").id], atol=1e-12)
    np.testing.assert_allclose(d.xpos[riding.body("thorax").id], Mo.thorax_point(D.default_description()))


def test_riding_model_exports_and_reloads(tmp_path):
    path = Mo.export_mjcf(D.with_base(D.default_description()), tmp_path / "riding.xml")
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.body("thorax").id == 1 and m.nq == 9 and m.nu == 12 and m.body_mass[1] == Mo.THORAX_MASS_KG


@pytest.mark.parametrize("mode", ["constant", "wrapping"])
def test_hinges_stay_relative_to_the_thorax(mode):
    """Muscle lengths (moment arms) depend on the hinges only, whatever the trunk's pose."""
    desc = D.with_moment_arms(D.default_description(), mode)
    m0, mb = Mo.build_model(desc), Mo.build_model(D.with_base(desc))
    d0, db = mujoco.MjData(m0), mujoco.MjData(mb)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = rng.uniform(-0.5, 1.5, 3)
        d0.qpos[:] = q
        db.qpos[:6] = np.r_[rng.uniform(-1, 1, 3), rng.uniform(-1.2, 1.2, 3)]
        db.qpos[6:] = q
        mujoco.mj_forward(m0, d0)
        mujoco.mj_forward(mb, db)
        np.testing.assert_allclose(db.actuator_length[:6], d0.actuator_length[:6], atol=1e-12)


def test_accelerating_trunk_acts_on_the_arm(fixed, riding):
    """Lifting the trunk at a is, for the arm, gravity g + a (Einstein's elevator)."""
    T, a_up = 41, 4.905
    t = np.arange(T) / 100.0
    z = np.zeros((T, 6))
    qpos, qvel, qacc = z.copy(), z.copy(), z.copy()
    qpos[:, 2], qvel[:, 2], qacc[:, 2] = 0.5 * a_up * t ** 2, a_up * t, a_up
    lift = SB.BaseTrajectory(100.0, qpos, qvel, qacc)
    u = np.full((T, 6), 0.05)
    q_lift = S.simulate(riding, u, base=lift).q
    heavy = copy.copy(fixed)
    heavy.opt.gravity[2] = -(9.81 + a_up)
    q_heavy = S.simulate(heavy, u).q
    q_still = S.simulate(fixed, u).q
    assert np.abs(q_still - q_heavy).max() > 0.1                                   # the arm feels it ...
    assert np.abs(q_lift - q_heavy).max() < 0.01 * np.abs(q_still - q_heavy).max()  # ... as gravity + a
    # a trunk at rest is the fixed trunk (the base's reaction drift is far below a microradian)
    assert np.abs(S.simulate(riding, u).q - q_still).max() < 1e-5
    assert np.abs(S.simulate(riding, u, base=SB.at_rest(T, 100.0)).q - q_still).max() < 1e-5


def test_base_follows_the_prescribed_trajectory(riding):
    T = 101
    t = np.arange(T) / 100.0
    qpos = np.c_[0.3 * np.sin(3 * t), 0.2 * t ** 2, 0.05 * np.sin(5 * t),
                 1.5 * t ** 2, 0.3 * np.sin(4 * t), -0.4 * np.sin(2 * t)]
    tr = trajectory(qpos)
    u = np.full((T, 6), 0.1)
    st = S.states(riding, u, base=tr)
    err = np.abs(S.base_positions(riding, st) - tr.qpos).max(axis=0)
    assert err.max() < 2e-4, err  # m / rad, whatever the arm does
    q = S.simulate(riding, u, base=tr).q
    np.testing.assert_array_equal(q, st[:, S.model_info(riding)["qadr"]])
    assert np.abs(q - S.simulate(riding, u).q).max() > 0.01  # the turning trunk swings the arm
    # the thorax body takes the trajectory's pose (intrinsic Z-X-Y about IJ)
    d = mujoco.MjData(riding)
    d.qpos[:6] = tr.qpos[70]
    mujoco.mj_kinematics(riding, d)
    p, R = SB.pose(tr, 70)
    np.testing.assert_allclose(d.xmat[riding.body("thorax").id].reshape(3, 3), R, atol=1e-12)
    np.testing.assert_allclose(d.xpos[riding.body("thorax").id], Mo.thorax_point(D.default_description()) + p,
                               atol=1e-12)
    qb = S.simulate_batch(riding, np.stack([u, u]), base=tr, threads=2)
    np.testing.assert_array_equal(qb[1], q)


def test_trunk_from_a_thorax_pose_round_trip(riding):
    T = 50
    t = np.arange(T) / 100.0
    R = Rotation.from_euler("ZX", np.c_[0.8 + 1.1 * t, 0.25 * np.sin(2 * t)]).as_matrix() @ np.array(Mo.THORAX_AXES0)
    ij = np.array(Mo.thorax_point(D.default_description()))
    origin = np.c_[2.0 + t, -1.0 + 0.3 * t, ij[2] - 0.1 * t]
    b = SB.from_thorax(origin, R, 100.0, ij, Mo.THORAX_AXES0, cutoff_hz=None)
    for k in (0, 25, 49):
        p, Rb = SB.pose(b, k)
        np.testing.assert_allclose(Rb @ np.array(Mo.THORAX_AXES0), R[k], atol=1e-9)
        np.testing.assert_allclose(p, origin[k] - np.r_[origin[0, :2], ij[2]], atol=1e-9)


def test_bad_trunk_input(fixed, riding):
    desc = D.default_description()
    bad = copy.deepcopy(desc)
    bad["settings"]["base"] = "yes"
    with pytest.raises(SynergistError, match=r"settings\.base"):
        Mo.build_model(bad)
    bad["settings"]["base"], bad["settings"]["thorax_pos_m"] = True, [0.0, float("nan"), 1.4]
    with pytest.raises(SynergistError, match=r"settings\.thorax_pos_m\[1\]"):
        Mo.build_model(bad)
    u = np.full((11, 6), 0.1)
    tr = SB.at_rest(11, 100.0)
    with pytest.raises(SynergistError, match="fixed trunk"):
        S.simulate(fixed, u, base=tr)
    with pytest.raises(SynergistError, match="12 frames"):
        S.simulate(riding, u, base=SB.at_rest(12, 100.0))
    nan = SB.at_rest(11, 100.0)
    nan.qpos[3, 2] = np.nan
    with pytest.raises(SynergistError, match="finite"):
        S.simulate(riding, u, base=nan)
    with pytest.raises(SynergistError, match="base"):
        models.load_arm("thesis", base="on")
    with pytest.raises(SynergistError, match="differ in size"):
        S.simulate_batch(riding, np.stack([u, u]), base=tr, models=[fixed, fixed])


def test_thesis_interface_rides_on_a_given_trunk():
    arm = models.load_arm("thesis")
    T = 31
    t = np.arange(T) / 100.0
    tr = trajectory(np.c_[np.zeros((T, 3)), 4.0 * t ** 2, np.zeros((T, 2))])  # yaw spin-up
    u = np.full((T, 6), 0.1)
    q = arm.simulate(u, base=tr).q
    assert arm.model.nq == 3 and arm.base_model.nq == 9  # the fixed model stays; the riding one is built
    assert q.shape == (T, 3) and np.abs(q - arm.simulate(u).q).max() > 1e-3
    np.testing.assert_array_equal(arm.simulate_batch(np.stack([u]), base=tr)[0], q)
    assert models.load_arm("thesis", base=True).summary()["options"] == {"base": True}


def test_real_pitch_rides_on_the_recorded_thorax():
    from synergist.analysis import angles

    if not PITCH.exists():
        pytest.fail(f"shared test data missing: {PITCH}")  # never skipped silently
    ja = angles.from_c3d(PITCH)
    arm = models.load_arm("thesis")
    tr = arm.trunk(ja, 100.0)
    assert tr.n_frames == 208 and np.ptp(tr.qpos[:, 3]) > np.radians(90)  # the trunk turns through > 90 deg
    q_target, _ = angles.thesis_targets(ja)
    q0 = np.asarray(q_target, dtype=float)[:, 0]
    u = np.full((tr.n_frames, 6), 0.1)
    res = arm.simulate(u, 100.0, q0=q0, base=tr)
    rate = np.abs(np.diff(res.q, axis=0)) * 100.0
    assert np.all(np.isfinite(res.q)) and rate.max() < 60.0  # rad/s: no blow-up
    st = S.states(arm.base_model, u, 100.0, q0=q0, base=tr)
    err = np.abs(S.base_positions(arm.base_model, st) - tr.qpos).max(axis=0)
    assert err[:3].max() < 2e-3 and err[3:].max() < 1e-2, err  # m, rad at trunk accelerations of 280 rad/s^2
    assert np.abs(res.q - arm.simulate(u, 100.0, q0=q0).q).max() > 0.1  # the recorded trunk moves the arm


def test_keyframe_optimisation_rides_on_the_trunk(riding):
    """Rollouts, tangent-linear sensitivities and the keyframe optimisation on a moving trunk."""
    from synergist.demo import data as demo_data
    from synergist.sim.thesis import optimise, sensitivity

    W, trials = demo_data.make_trials(seed=0)
    C = [t for t in trials if t["condition"] == "7m"][-1]["C"]
    T = C.shape[1]
    t = np.arange(T) / 100.0
    tr = trajectory(np.c_[0.4 * t, np.zeros(T), 0.05 * np.sin(3 * t), 1.2 * np.sin(1.5 * t),
                          0.2 * np.sin(2 * t), 0.3 * t])
    a = S.activations_from_synergies(W, C)
    q_t = S.simulate(riding, a, q0=[0.9, 1.0, -0.3], base=tr).q
    sim = sensitivity.ArmRollout(riding, 100.0, q0=q_t[0], base=tr)
    st = sim.run(a[None])[0]
    np.testing.assert_array_equal(sim.angles(st), S.simulate(riding, a, q0=q_t[0], base=tr).q)
    A, B = sim.linearise(st, a)
    d = np.zeros_like(a)
    d[60:90, 0], d[100:130, 2] = 1.0, -0.5
    dq = sim.angle_sensitivities(A, B, d[:, :, None])[:, :, 0]
    fd = (sim.angles(sim.run((a + 1e-5 * d)[None])[0]) - sim.angles(st)) / 1e-5
    assert np.abs(fd).max() > 0.1 and np.abs(dq - fd).max() < 1e-3 * np.abs(fd).max()
    C0 = np.clip(np.roll(C, 8, axis=1) * 0.9, 0.0, 1.0)
    kf = np.r_[np.arange(0, T, 10), T - 1]
    res = optimise.optimise_keys(riding, W, kf, C0[:, kf], np.arange(T), q_t, optimise.OptimiseSettings(max_iter=4),
                                 base=tr)
    assert min(res.r2_before.values()) < 0.6 and min(res.r2_after.values()) > 0.95, res.r2_after
    replay = S.simulate(riding, S.activations_from_synergies(W, res.C), q0=res.q0, qd0=res.qd0, base=tr).q
    np.testing.assert_array_equal(res.q, replay)
    with pytest.raises(SynergistError, match="frames"):
        optimise.optimise_keys(riding, W, kf, C0[:, kf], np.arange(T), q_t, base=tr.head(T - 1))
