"""MyoArm adaptation (bounded group scalings), keyframe optimisation on 7 DoF, marker targets."""

import copy

import mujoco
import numpy as np
import pytest

from synergist.errors import SynergistError
from synergist.sim import keys as K
from synergist.sim.myoarm import adapt as MA
from synergist.sim.myoarm import muscle_map as MM
from synergist.sim.myoarm import optimise as MO
from synergist.sim.myoarm import simulate as MS
from synergist.sim.myoarm import spec as Sp
from synergist.sim.myoarm import targets as Tg

FAST = Sp.Options(girdle="locked", hand_muscles="none", timestep_s=0.005)
Q0 = np.array([0.3, 0.5, 0.2, 1.0, 0.3, 0.0, 0.0])
CHANNELS = ["DeltA", "DeltM", "DeltP", "Bic", "TrpLg", "TrapU", "Supra", "Infra", "Subscap", "Pec", "Lasti"]


@pytest.fixture(scope="module")
def setup():
    model = Sp.build(FAST)[0]
    mm = MM.build(CHANNELS, MS.info(model).muscle_names)
    rng = np.random.default_rng(0)
    W = rng.uniform(0, 1, (len(CHANNELS), 2))
    W /= np.linalg.norm(W, axis=0)
    return model, mm, W


def planted(model, mm, W, T=101, step=10):
    kf = K.key_grid(T, step)
    t = np.arange(T) / 100.0
    true = np.vstack([0.25 + 0.2 * np.sin(2 * np.pi * t[kf]), 0.2 + 0.15 * np.cos(2 * np.pi * t[kf] / 0.7)])
    C = np.vstack([K.curve_from_keys(kf, true[i], np.arange(T)) for i in range(2)])
    q = MS.simulate(model, mm.excitations(W, C), 100.0, Q0).q
    return kf, true, C, q


def test_group_scalings_keep_tendon_and_bounds(setup):
    model, _, _ = setup
    ref = MA.published(model)
    m2 = MA.apply(copy.copy(model), {"deltoid_anterior": (1.5, 0.9)}, ref)
    a = model.actuator("DELT1").id
    assert m2.actuator_gainprm[a, 2] == pytest.approx(1.5 * ref["DELT1"]["F0_N"])
    assert m2.actuator_biasprm[a, 2] == pytest.approx(1.5 * ref["DELT1"]["F0_N"])
    new = MA.published(m2)["DELT1"]
    assert new["l_o_m"] == pytest.approx(0.9 * ref["DELT1"]["l_o_m"]) and new["l_t_m"] == pytest.approx(ref["DELT1"]["l_t_m"])
    assert MA.published(m2)["DELT2"] == ref["DELT2"] and model.actuator_gainprm[a, 2] == ref["DELT1"]["F0_N"]
    with pytest.raises(SynergistError, match="no muscle group 'neck'"):
        MA.apply(copy.copy(model), {"neck": (1, 1)})


def test_adaptation_recovers_a_planted_scaling_and_flags_bounds(setup):
    model, mm, W = setup
    kf, true, C, _ = planted(model, mm, W, T=61)
    groups = ["elbow_flexors", "elbow_extensors"]
    truth = MA.apply(copy.copy(model), {"elbow_flexors": (1.6, 1.0), "elbow_extensors": (0.7, 1.0)}, MA.published(model))
    u = mm.excitations(W, C)
    q_t = MS.simulate(truth, u, 100.0, Q0).q
    res = MA.adapt(model, u, q_t, q0=Q0, groups=groups, max_iter=8, reg=0.0)
    assert res.cost_after < 0.05 * res.cost_before
    assert res.r2_after["elbow_flexion"] > 0.99 > res.r2_before["elbow_flexion"]
    assert res.scalings["elbow_flexors"][0] == pytest.approx(1.6, rel=0.15)
    rows = {r["group"]: r for r in res.report["groups"]}
    m = rows["elbow_flexors"]["muscles"][0]
    assert m["muscle"] == "BIClong" and m["F0_N_fitted"] == pytest.approx(res.scalings["elbow_flexors"][0] * m["F0_N_published"])
    # a target that needs more than 2 x the published force hits the bound and says so
    strong = MA.apply(copy.copy(model), {"elbow_flexors": (4.0, 1.0)}, MA.published(model))
    q_s = MS.simulate(strong, u, 100.0, Q0).q
    res2 = MA.adapt(model, u, q_s, q0=Q0, groups=["elbow_flexors"], max_iter=6, reg=0.0)
    assert res2.scalings["elbow_flexors"][0] == pytest.approx(MA.F0_BOUNDS[1])
    assert any("elbow_flexors: F0 x at its upper bound 2" in h for h in res2.report["bounds_hit"])


def test_keyframe_optimisation_all_seven_dof(setup):
    model, mm, W = setup
    kf, true, C, q = planted(model, mm, W)
    start = np.clip(true + np.random.default_rng(1).normal(0, 0.06, true.shape), 0, 1)
    T = q.shape[0]
    res = MO.optimise_keys(model, mm, W, kf, start, np.arange(T), q, q0=Q0, n_frames=T, max_iter=12)
    assert min(res.r2_after.values()) > 0.995
    assert min(res.r2_before.values()) < 0.99
    assert res.objective_after < 0.05 * res.objective_before
    rows = res.table()
    assert [r["dof"] for r in rows] == list(Sp.DOFS) and all(r["r2_after"] >= r["r2_before"] - 1e-9 for r in rows)


def test_a_warm_restart_after_a_small_edit_takes_fewer_throws_and_checks_what_it_fits(setup):
    """Re-optimising after one key moved (the animator's nudge), from the last solve's Jacobian and
    regulariser (``warm``): no march, fewer throws than the cold solve from the same keys, the fit
    kept; a warm start from another problem (model, key frames, targets) is refused with the reason."""
    model, mm, W = setup
    kf, true, C, q = planted(model, mm, W)
    T = q.shape[0]
    start = np.clip(true + np.random.default_rng(4).normal(0, 0.06, true.shape), 0, 1)
    kw = dict(q0=Q0, n_frames=T, max_iter=12, march=True, window=4, step=2, lookahead=10)
    first = MO.optimise_keys(model, mm, W, kf, start, np.arange(T), q, **kw)
    w = first.warm
    assert w is not None and w.jacobian.shape == (w.n_residuals, true.size) and w.regulariser > 0
    v = first.key_values.copy()
    v[0, 5] = min(1.0, v[0, 5] + 0.05)
    warm = MO.optimise_keys(model, mm, W, kf, v, np.arange(T), q, warm=w, **kw)
    cold = MO.optimise_keys(model, mm, W, kf, v, np.arange(T), q, **kw)
    assert "warm start:" in warm.message and "marching start" not in warm.message, warm.message
    assert "marching start" in cold.message
    assert warm.started_warm and not cold.started_warm
    print("warm", warm.rollouts, warm.objective_after, "cold", cold.rollouts, cold.objective_after)
    assert warm.rollouts < 0.5 * cold.rollouts
    assert warm.objective_after < 0.2 * warm.objective_before and min(warm.r2_after.values()) > 0.99
    # refused, with the reason, where the Jacobian belongs to another problem
    other = copy.copy(model)
    other.actuator_gainprm = model.actuator_gainprm.copy()
    other.actuator_gainprm[0, 2] *= 1.5
    r = MO.optimise_keys(other, mm, W, kf, v, np.arange(T), q, warm=w, **{**kw, "max_iter": 1, "march": False})
    assert "no warm start (the model changed)" in r.message
    kf2 = K.key_grid(T, 20)
    r = MO.optimise_keys(model, mm, W, kf2, v[:, ::2][:, :kf2.size], np.arange(T), q, warm=w,
                         **{**kw, "max_iter": 1, "march": False})
    assert "no warm start (the key frames changed)" in r.message
    r = MO.optimise_keys(model, mm, W, kf, v, np.arange(0, T, 2), q[::2], warm=w, **{**kw, "max_iter": 1, "march": False})
    assert "no warm start (the target frames changed)" in r.message
    with pytest.raises(SynergistError, match="march_method 'newton' is not one of trust-region, lm"):
        MO.optimise_keys(model, mm, W, kf, v, np.arange(T), q, march_method="newton", **kw)


def test_trial_points_side_by_side_give_mujoco_minimizes_solve_bit_for_bit(setup):
    """Two threads: the global solve's trial points two regulariser rungs at a time in two lanes
    (``sim.lm``); one thread: mujoco.minimize one by one. Same keys, same throw, fewer residual calls."""
    model, mm, W = setup
    kf, true, C, q = planted(model, mm, W)
    T = q.shape[0]
    start = np.clip(true + np.random.default_rng(1).normal(0, 0.06, true.shape), 0, 1)
    calls = {}
    res = {}
    for threads in (1, 2):
        orig = MO.KeyProblem.residual
        n = []

        def counted(self, X, orig=orig, n=n):
            n.append(np.asarray(X).reshape(self.N * self.K, -1).shape[1])
            return orig(self, X)

        MO.KeyProblem.residual = counted
        try:
            res[threads] = MO.optimise_keys(model, mm, W, kf, start, np.arange(T), q, q0=Q0, n_frames=T, max_iter=8,
                                            threads=threads)
        finally:
            MO.KeyProblem.residual = orig
        calls[threads] = n
    a, b = res[1], res[2]
    assert np.array_equal(a.key_values, b.key_values) and np.array_equal(a.q, b.q)
    assert a.objective_after == b.objective_after and a.iterations == b.iterations
    assert max(calls[1]) == 1 and max(calls[2]) == 2
    assert len(calls[2]) < len(calls[1]) and b.rollouts >= a.rollouts


def test_grouped_jacobian_equals_full_differences(setup):
    model, mm, W = setup
    kf, true, C, q = planted(model, mm, W, T=61)
    T = q.shape[0]
    a = MO.KeyProblem(model, mm, W, kf, true * 0.9, np.arange(T), q, q0=Q0, n_frames=T, groups=4)
    b = MO.KeyProblem(model, mm, W, kf, true * 0.9, np.arange(T), q, q0=Q0, n_frames=T, groups=1)
    x = a.x0()
    X = x[:, None] + np.random.default_rng(3).uniform(-0.05, 0.05, (x.size, 5))
    for (v1, C1, a1), col in zip(a._parts_many(X), X.T):  # the batched curves are the one-by-one ones
        v2, C2, a2 = a._parts(col)
        assert np.array_equal(v1, v2) and np.abs(C1 - C2).max() <= 1e-12 and np.abs(a1 - a2).max() <= 1e-12
    Ja, Jb = a.fd_jacobian(x), b.fd_jacobian(x)
    np.testing.assert_allclose(Ja, Jb, atol=1e-9)
    assert np.abs(Ja).max() > 0.5 and a.rollouts < b.rollouts
    # the march only ever lowers the objective; its trust-region windows (the default) on Broyden
    # Jacobians spend fewer rollouts than mujoco.minimize's LM on its own differences
    spent = {}
    for method in ("trust-region", "lm"):
        r0 = a.rollouts
        xm = a.march(x, window=3, step=2, lookahead=5, max_iter=3, method=method)
        spent[method] = a.rollouts - r0
        assert a.objective(xm) <= a.objective(x), method
    assert spent["trust-region"] < spent["lm"], spent
    with pytest.raises(SynergistError, match="unknown DoF 'wrist'"):
        MO.KeyProblem(model, mm, W, kf, true, np.arange(T), q, q0=Q0, weights={"wrist": 1.0})


def test_shoulder_coordinates_invert_the_model(setup):
    """ISB Y-X-Y angles of the model's own humerus -> back to its MoBL-ARMS coordinates."""
    from synergist.analysis.angles import joint_angles as JA

    model, _, _ = setup
    rng = np.random.default_rng(2)
    qs = np.c_[rng.uniform(-0.5, 1.5, 8), rng.uniform(0.3, 2.0, 8), rng.uniform(-0.8, 1.0, 8)]
    data = mujoco.MjData(model)
    Rt, Rh = [], []
    for q in qs:
        mujoco.mj_setState(model, data, MS.initial_state(model, np.r_[q, np.zeros(4)])[0],
                           mujoco.mjtState.mjSTATE_FULLPHYSICS)
        mujoco.mj_kinematics(model, data)
        Rt.append(data.xmat[model.body("torso").id].reshape(3, 3).copy())
        Rh.append(data.xmat[model.body("humerus_r").id].reshape(3, 3).copy())
    plane, elev, rot = JA._shoulder(np.array(Rt), np.array(Rh))
    back = Tg.shoulder_coordinates(model, plane, elev, rot)
    np.testing.assert_allclose(back, qs, atol=1e-6)
    # the plain relation of analysis/angles is within a few degrees of the exact one
    approx = np.c_[plane, elev, rot + plane]
    approx[:, [0, 2]] -= 2 * np.pi * np.round((approx[:, [0, 2]] - qs[:, [0, 2]]) / (2 * np.pi))
    assert np.abs(approx - qs).max() < np.radians(8)


def test_screened_march_leaves_a_joint_limit_the_local_solve_cannot():
    """Triceps full on, biceps off: the elbow sits on its extension limit, where a small change
    of the keys moves nothing (zero difference Jacobian). The unscreened march stays there;
    the screened one (KeyProblem.march(screen=...)) finds the flexed target. On the muscles as
    myo-sim ships them (vmax 1.5 l_o/s on the forearm muscles): with the source's 10 l_o/s the
    unscreened march already leaves the limit (r^2 0.91), so the limit case needs the slow muscles."""
    from dataclasses import replace

    model = Sp.build(replace(FAST, vmax="myo-sim"))[0]
    mm = MM.build(["TrpLg", "Bic"], MS.info(model).muscle_names)
    W, T = np.eye(2), 81
    kf = K.key_grid(T, 10)
    t = np.arange(T) / 100.0
    true = np.vstack([0.1 + 0.05 * np.sin(2 * np.pi * t[kf]), 0.3 + 0.1 * np.cos(2 * np.pi * t[kf])])
    C = np.vstack([K.curve_from_keys(kf, true[i], np.arange(T)) for i in range(2)])
    q = MS.simulate(model, mm.excitations(W, C), 100.0, Q0).q
    assert np.degrees(q[20:, 3]).min() > 100  # the target flexes the elbow beyond 100 deg
    start = np.vstack([np.ones(kf.size), np.zeros(kf.size)])
    r2 = {}
    for screen in (0, 8):
        p = MO.KeyProblem(model, mm, W, kf, start, np.arange(T), q, q0=Q0, n_frames=T, reg_orig=0.0)
        assert np.degrees(p.evaluate(p.x0())["q"][20:, 3]).max() < 1  # pinned at full extension
        xm = p.march(p.x0(), window=4, step=2, lookahead=20, max_iter=6, screen=screen, seed=0)
        r2[screen] = MO.r2_at(p.evaluate(xm)["q"], p.idx, p.tq)["elbow_flexion"]
    assert r2[0] < 0 and r2[8] > 0.9, r2  # measured -12.0 and 0.936
    levels = p._screen_levels(8, seed=3)
    assert levels.shape == (9, 2) and np.all(levels[0] == 0) and np.all((levels >= 0) & (levels <= p.c_max))
    np.testing.assert_array_equal(levels, p._screen_levels(8, seed=3))  # seeded: the same candidates
    assert not np.array_equal(levels, p._screen_levels(8, seed=4))
    with pytest.raises(SynergistError, match="screen = -1"):
        p._screen_levels(-1, seed=0)


def test_moment_arms_and_passive_dofs(setup):
    from synergist.sim.myoarm import moment_arms

    model, mm, W = setup
    cross = moment_arms.crossings(model)
    assert cross["BRA"] == ("elbow_flexion",) and cross["TRIlat"] == ("elbow_flexion",)
    assert "shoulder_elv" in cross["DELT2"] and "elbow_flexion" not in cross["DELT2"]
    assert {"shoulder_elv", "elbow_flexion"} <= set(cross["BIClong"]) and "flexion" in cross["FCR"]
    # the shoulder/arm channels of CHANNELS reach no wrist muscle: the wrist is passive
    assert moment_arms.passive_dofs(model, mm, W) == ("flexion", "deviation")
    assert moment_arms.passive_dofs(model, mm, W, kinematic=("deviation",)) == ("flexion",)
    wrist = MM.build(CHANNELS + ["WrstF"], MS.info(model).muscle_names)
    assert moment_arms.passive_dofs(model, wrist, np.vstack([W, [[0.0, 0.5]]])) == ()
    # a channel whose weights are all zero steers nothing
    assert moment_arms.passive_dofs(model, wrist, np.vstack([W, [[0.0, 0.0]]])) == ("flexion", "deviation")


def _shoulder_coordinates_by_states(model, plane, elevation, rotation):
    """:func:`targets.shoulder_coordinates` as it was defined, each residual's pose a full-physics
    state from ``MS.initial_state`` (the reference for the direct qpos it sets now)."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    inf, data = MS.info(model), mujoco.MjData(model)
    torso, hum = model.body("torso").id, model.body("humerus_r").id
    R_isb = Rotation.from_euler("YXY", np.c_[plane + np.pi, elevation, rotation + np.pi]).as_matrix()
    lo, hi = inf.range[:3, 0], inf.range[:3, 1]

    def rel(x):
        mujoco.mj_setState(model, data, MS.initial_state(model, np.r_[x, np.zeros(4)])[0],
                           mujoco.mjtState.mjSTATE_FULLPHYSICS)
        mujoco.mj_kinematics(model, data)
        return data.xmat[torso].reshape(3, 3).T @ data.xmat[hum].reshape(3, 3)

    out, guess = np.empty((len(plane), 3)), None
    for k in range(len(plane)):
        approx = np.array([plane[k], elevation[k], rotation[k] + plane[k]])
        fun = lambda x: Rotation.from_matrix(R_isb[k].T @ rel(x)).as_rotvec()  # noqa: E731
        sol = least_squares(fun, np.clip(approx if guess is None else guess, lo - 1.0, hi + 1.0), method="lm",
                            xtol=1e-10, ftol=1e-10)
        if np.linalg.norm(sol.fun) > 1e-3 and guess is not None:
            sol = least_squares(fun, approx, method="lm", xtol=1e-10, ftol=1e-10)
        out[k] = guess = sol.x
    return out


@pytest.mark.parametrize("girdle", ["coupled", "locked"])
def test_shoulder_coordinates_pose_the_model_as_its_initial_state_does(girdle):
    """The shoulder targets' residuals set qpos directly (the reset pose, the arm DoF clipped, the
    girdle's couplings): the same solutions bit for bit as posing each residual through a
    full-physics initial state, on the coupled girdle (ten coupled joints) and the locked one."""
    model = Sp.build(Sp.Options(girdle=girdle, hand_muscles="none", timestep_s=0.005))[0]
    t = np.linspace(0.0, 1.0, 25)
    plane, elev, rot = 0.4 + 0.8 * np.sin(3 * t), 0.5 + 1.2 * t, -0.6 + 1.5 * np.cos(2 * t)
    ref = _shoulder_coordinates_by_states(model, plane, elev, rot)
    got = Tg.shoulder_coordinates(model, plane, elev, rot)
    for j in (0, 2):  # shoulder_coordinates also unwraps plane and rotation near the approximations
        ref[:, j] = np.unwrap(ref[:, j])
        ref[:, j] -= 2 * np.pi * np.round(np.nanmedian(ref[:, j] - (plane if j == 0 else rot + plane)) / (2 * np.pi))
    assert np.ptp(got, axis=0).min() > 0.3 and np.array_equal(got, ref)
