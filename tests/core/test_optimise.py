"""Coefficient re-optimisation: keys, sensitivities, keyframe method, thesis stepwise method."""

import dataclasses

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from synergist.demo import data as demo_data
from synergist.analysis import emg, nmf
from synergist.errors import Cancelled, SynergistError
from synergist.sim import activation, keys
from synergist.sim.thesis import description, model, optimise
from synergist.demo import targets as demo_targets
from synergist.sim.thesis import sensitivity, simulate, stepwise
from synergist.sim import xcorr

from perturb import every, perturbed

RATE_HZ = 100.0


# fixtures `arm` (the default arm) and `throw` (the planted 7 m demo throw): conftest.py


# --- keys ---------------------------------------------------------------------------------
def test_curve_from_keys_is_pchip_held_constant_outside():
    f = np.array([5.0, 12.0, 20.0, 31.0])
    v = np.array([[0.1, 0.9, 0.4, 0.0], [0.0, 0.0, 1.0, 1.0]])
    t = np.arange(40.0)
    c = keys.curve_from_keys(f, v, t)
    inside = (t >= 5) & (t <= 31)
    np.testing.assert_allclose(c[:, inside], PchipInterpolator(f, v, axis=1)(t[inside]), atol=1e-12)
    np.testing.assert_allclose(c[:, f.astype(int)], v, atol=1e-12)
    assert np.all(c[:, t < 5] == v[:, :1]) and np.all(c[:, t > 31] == v[:, -1:])
    assert c.min() >= 0.0 and c.max() <= 1.0  # no overshoot outside the key values
    np.testing.assert_allclose(keys.curve_from_keys([3.0], [[0.7]], t), np.full((1, 40), 0.7))


def test_bezier_handles_reproduce_the_curve():
    f = np.array([0.0, 7.0, 15.0, 30.0, 42.0])
    v = np.array([0.05, 0.6, 0.55, 0.95, 0.1])
    left, right = keys.bezier_handles(f, v)
    s = np.linspace(0.0, 1.0, 51)[:, None]
    for k in range(len(f) - 1):
        p = [np.array([f[k], v[k]]), right[k], left[k + 1], np.array([f[k + 1], v[k + 1]])]
        pts = ((1 - s) ** 3 * p[0] + 3 * (1 - s) ** 2 * s * p[1] + 3 * (1 - s) * s ** 2 * p[2]
               + s ** 3 * p[3])
        np.testing.assert_allclose(pts[:, 1], keys.curve_from_keys(f, v, pts[:, 0]), atol=1e-12)
    assert left[0, 1] == v[0] and right[-1, 1] == v[-1]  # flat outer handles


def test_reduce_keys_meets_tolerance(throw):
    _, C, _ = throw
    t = np.arange(C.shape[1], dtype=float)
    for tol in (0.02, 0.005):
        k = keys.reduce_keys(t, C, tol)
        err = np.abs(keys.curve_from_keys(t[k], C[:, k], t) - C).max()
        assert err <= tol and k[0] == 0 and k[-1] == C.shape[1] - 1
        assert len(k) < C.shape[1] // 3
    assert len(keys.reduce_keys(t, C, 0.005)) > len(keys.reduce_keys(t, C, 0.02))
    with pytest.raises(SynergistError, match="increase"):
        keys.curve_from_keys([0.0, 3.0, 3.0], [0.1, 0.2, 0.3], t)


# --- sensitivities ------------------------------------------------------------------------
def test_rollout_matches_simulate_and_sensitivities_match_differences(arm, throw):
    W, C, q_t = throw
    a = simulate.activations_from_synergies(W, C)
    sim = sensitivity.ArmRollout(arm, RATE_HZ, q0=q_t[0])
    states = sim.run(a[None])[0]
    np.testing.assert_array_equal(sim.angles(states), simulate.simulate(arm, a, q0=q_t[0]).q)
    A, B = sim.linearise(states, a)
    d = np.zeros_like(a)
    d[60:90, 0] = 1.0  # more DeltA in the cocking phase
    d[100:130, 2] = -0.5  # less Bic around release
    dq = sim.angle_sensitivities(A, B, d[:, :, None])[:, :, 0]
    h = 1e-5
    q_h = sim.angles(sim.run((a + h * d)[None])[0])
    fd = (q_h - sim.angles(states)) / h
    assert np.abs(fd).max() > 0.1
    assert np.abs(dq - fd).max() < 1e-3 * np.abs(fd).max()


def test_sensitivities_from_muscles_that_are_off_take_the_activation_branch(arm):
    """Muscles settled off (u = act = 0): MuJoCo's activation switches time constant with the sign of
    u - act, so a single linearisation there is wrong for sustained rises (5x) or for a one-sample
    pulse; the branch-aware sensitivities match differences for pulses of 1, 3 and 10 samples."""
    T = 60
    a = np.zeros((T, 6))
    a[40:] = 0.3
    sim = sensitivity.ArmRollout(arm, RATE_HZ)
    states = sim.run(a[None])[0]
    A, B, switch = sim.linearise(states, a, branches=True)
    assert switch.k.size >= 6 * 30  # every muscle off for the first 40 samples
    A0, B0 = sim.linearise(states, a)
    np.testing.assert_array_equal(A, A0)
    np.testing.assert_array_equal(B, B0)
    for start, length in ((5, 1), (5, 3), (5, 10), (30, 5)):
        d = np.zeros_like(a)
        d[start:start + length, 0] = 1.0
        h = 1e-6
        fd = (sim.angles(sim.run((a + h * d)[None])[0]) - sim.angles(states)) / h
        dq = sim.angle_sensitivities(A, B, d[:, :, None], branches=switch)[:, :, 0]
        assert np.abs(fd).max() > 0.5
        assert np.abs(dq - fd).max() < 1e-4 * np.abs(fd).max(), (start, length)
        if length > 1:  # one Jacobian (no branches) is far off
            plain = sim.angle_sensitivities(A, B, d[:, :, None])[:, :, 0]
            assert np.abs(plain - fd).max() > 0.3 * np.abs(fd).max()


def test_a_dof_whose_muscles_no_synergy_drives_is_not_matched(arm, throw):
    """W rows 0 for m5, m6 (mapped to none): the wrist is left out of the objective (weight 0, a
    note), its r^2 still reported; every matched DoF undriven is refused in one line."""
    W, C, q_t = throw
    T = C.shape[1]
    W0 = W.copy()
    W0[4:] = 0.0
    kf = every(10, T)
    res = optimise.optimise_keys(arm, W0, kf, C[:, kf], np.arange(T), q_t, optimise.OptimiseSettings(max_iter=3))
    assert res.weights == {"shoulder": 1.0, "elbow": 1.0, "wrist": 0.0}
    assert res.notes == ["wrist: not matched (weight 0): no synergy drives its muscles m5, m6 (W rows 0)"]
    assert set(res.r2_after) == {"shoulder", "elbow", "wrist"}
    full = optimise.optimise_keys(arm, W, kf, C[:, kf], np.arange(T), q_t, optimise.OptimiseSettings(max_iter=0))
    assert full.notes == [] and full.weights["wrist"] == 1.0
    with pytest.raises(SynergistError, match=r"^optimise: no synergy drives a muscle of wrist"):
        optimise.optimise_keys(arm, W0, kf, C[:, kf], np.arange(T), q_t,
                               optimise.OptimiseSettings(dofs=("wrist",), max_iter=1))


def test_key_jacobian_matches_differences_where_a_synergy_is_off(arm, throw):
    """The tangent Jacobian of the key problem is its forward differences, also for keys at 0
    where a = W c = 0 (a synergy off: raising its key raises a; the clip's inside mask hid that,
    so a keyframe refinement with synergies off stalled on 'insufficient reduction')."""
    W, C, q_t = throw
    T = C.shape[1]
    kf = every(10, T)
    v = C[:, kf].copy()
    v[:, :6] = 0.0  # both synergies off over the first 6 keys: every a = W c = 0 there
    v[1, -6:] = 0.0
    prob = optimise.KeyProblem(arm, W, kf, v, np.arange(T), q_t)
    x = prob.x0()
    assert np.any(np.einsum("mn,nt->tm", W, prob.evaluate(x)["C"]) <= 0.0)
    J = prob.jacobian(x)
    r0 = prob.evaluate(x)["r"].copy()
    h = 1e-6
    cols = [1, 3, 8, prob.K + 2, prob.K + prob.K - 3, prob.K + 8]  # keys at 0 (both curves) and inside
    for j in cols:
        xp = x.copy()
        xp[j] += h
        fd = (prob.evaluate(xp)["r"] - r0) / h
        assert np.abs(fd).max() > 1e-3, j
        assert np.abs(J[:, j] - fd).max() < 1e-3 * np.abs(fd).max(), (j, np.abs(J[:, j] - fd).max(), np.abs(fd).max())


# --- keyframe method ----------------------------------------------------------------------
def test_keyframes_reach_dense_targets_from_perturbed_start(arm, throw):
    W, C, q_t = throw
    T = C.shape[1]
    C0 = perturbed(C)
    kf = every(10, T)
    idx = np.arange(T)
    msgs = []
    res = optimise.optimise_keys(arm, W, kf, C0[:, kf], idx, q_t, q_reference=q_t,
                                 progress=lambda f, m: msgs.append((f, m)))
    assert min(res.r2_before.values()) < 0.5  # the start is far off
    assert min(res.r2_after.values()) >= 0.99, res.r2_after
    assert res.objective_after < 0.05 * res.objective_before
    assert not res.cancelled and res.iterations >= 1 and msgs and msgs[-1][0] == 1.0
    assert res.C.shape == C.shape and res.C.min() >= 0 and res.C.max() <= 1
    assert np.all((res.key_values >= 0) & (res.key_values <= 1))
    # the result's curves are the keys' curves, and its motion is theirs
    np.testing.assert_allclose(res.C, keys.curve_from_keys(kf, res.key_values, np.arange(T)), atol=1e-12)
    q = simulate.simulate(arm, simulate.activations_from_synergies(W, res.C), q0=q_t[0]).q
    np.testing.assert_allclose(q, res.q, atol=1e-12)


def test_keyframes_sparse_targets_every_10_frames(arm, throw):
    W, C, q_t = throw
    T = C.shape[1]
    C0 = perturbed(C, seed=2)
    kf = every(10, T)
    idx = np.arange(0, T, 10)
    res = optimise.optimise_keys(arm, W, kf, C0[:, kf], idx, q_t[idx], q_reference=q_t)
    assert min(res.r2_before.values()) < 0.9
    assert min(res.r2_after.values()) >= 0.99, res.r2_after
    assert min(res.r2_dense_after.values()) >= 0.95, res.r2_dense_after  # between the keys too


def test_keyframes_five_synergies_from_nmf(arm, throw):
    """5 synergies extracted by NMF from the demo's noisy EMG envelopes."""
    W, trials = demo_data.make_trials(seed=0)
    rng = np.random.default_rng([0, 1])
    env = [emg.envelope(demo_data.raw_emg(t["A"], rng), demo_data.EMG_RATE_HZ)[0][:, :t["A"].shape[1]]
           for t in trials]
    A = np.concatenate(env, axis=1)
    A *= np.concatenate([t["A"] for t in trials], axis=1).max() / A.max()  # one global scale
    W5, C5, info = nmf.factorise(A, 5, restarts=2, seed=0)
    T = trials[-1]["A"].shape[1]
    q_t = demo_targets.target_angles(W, trials[-1]["C"], RATE_HZ)
    C_start = np.clip(C5[:, -T:], 0.0, 1.0)  # the last trial's extracted coefficients
    kf = every(10, T)
    res = optimise.optimise_keys(arm, W5, kf, C_start[:, kf], np.arange(T), q_t,
                                 optimise.OptimiseSettings(max_iter=25))
    assert res.key_values.shape == (5, len(kf))
    assert min(res.r2_before.values()) < 0.9
    assert min(res.r2_after.values()) >= 0.99, res.r2_after


def test_cancel_leaves_everything_unchanged(arm, throw):
    W, C, q_t = throw
    T = C.shape[1]
    kf = every(10, T)
    kv = perturbed(C)[:, kf]
    kv_copy, W_copy = kv.copy(), W.copy()
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) > 3

    with pytest.raises(Cancelled):  # the one errors.Cancelled
        optimise.optimise_keys(arm, W, kf, kv, np.arange(T), q_t, cancel=cancel)
    assert len(calls) == 4
    np.testing.assert_array_equal(kv, kv_copy)
    np.testing.assert_array_equal(W, W_copy)
    assert optimise.Cancelled is Cancelled  # no second class

    def progress(fraction, message):  # a job's progress callback that raises on Esc
        raise Cancelled()

    with pytest.raises(Cancelled):
        optimise.optimise_keys(arm, W, kf, kv, np.arange(T), q_t, progress=progress)


def test_settings_dataclass(arm, throw):
    W, C, q_t = throw
    T = C.shape[1]
    kf = every(20, T)
    kv = perturbed(C)[:, kf]
    s = optimise.OptimiseSettings(max_iter=3, seed=7, weights=[1.0, 2.0, 0.5])
    a = optimise.optimise_keys(arm, W, kf, kv, np.arange(0, T, 5), q_t[::5], s)
    b = optimise.optimise_keys(arm, W, kf, kv, np.arange(0, T, 5), q_t[::5],
                               optimise.OptimiseSettings(max_iter=3, seed=7, weights=(1.0, 2.0, 0.5)))
    np.testing.assert_array_equal(a.key_values, b.key_values)
    assert a.settings == b.settings == s and a.seed == 7 and a.iterations <= 3
    assert dataclasses.replace(s, max_iter=0).max_iter == 0 and s.max_iter == 3  # frozen, copied
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.max_iter = 4
    for bad, match in ((dict(max_iter=-1), "max_iter"), (dict(jacobian="bfgs"), "jacobian"),
                       (dict(reg_orig=float("nan")), "reg_orig"), (dict(threads=0), "threads")):
        with pytest.raises(SynergistError, match=match):
            optimise.OptimiseSettings(**bad)
    with pytest.raises(TypeError):  # the tunables are settings fields, not keywords
        optimise.optimise_keys(arm, W, kf, kv, np.arange(0, T, 5), q_t[::5], max_iter=3)


def test_keyframes_deterministic_and_frames_option(arm, throw):
    W, C, q_t = throw
    T = C.shape[1]
    kf = every(20, T)
    kv = perturbed(C)[:, kf]
    runs = [optimise.optimise_keys(arm, W, kf, kv, np.arange(0, T, 5), q_t[::5],
                                   optimise.OptimiseSettings(max_iter=3, seed=7))
            for _ in range(2)]
    np.testing.assert_array_equal(runs[0].key_values, runs[1].key_values)
    assert runs[0].seed == 7
    res = optimise.optimise_keys(arm, W, kf, kv, np.arange(0, T, 5), q_t[::5],
                                 optimise.OptimiseSettings(max_iter=8, optimise_frames=True))
    moved = res.key_frames[:, 1:-1] - kf[1:-1]
    assert np.any(np.abs(moved) > 1e-3)
    assert np.all(np.diff(res.key_frames, axis=1) > 0)  # keys stay in order
    assert res.objective_after < runs[0].objective_before


def test_keyframes_bad_input(arm, throw):
    W, C, q_t = throw
    kf = every(10, C.shape[1])
    with pytest.raises(SynergistError, match="target_q"):
        optimise.optimise_keys(arm, W, kf, C[:, kf], np.arange(10), q_t[:5])
    with pytest.raises(SynergistError, match="weights"):
        optimise.optimise_keys(arm, W, kf, C[:, kf], np.arange(10), q_t[:10],
                               optimise.OptimiseSettings(weights=[1, -1, 1]))
    with pytest.raises(SynergistError, match="key_frames"):
        optimise.optimise_keys(arm, W, kf[:-1], C[:, kf], np.arange(10), q_t[:10])
    with pytest.raises(SynergistError, match="target frames"):
        optimise.optimise_keys(arm, W, kf, C[:, kf], np.array([0, 500]), q_t[:2], n_frames=200)


# --- thesis stepwise method ---------------------------------------------------------------
def test_stepwise_keeps_exact_coefficients_and_filters(arm, throw):
    """Targets made by constant coefficients: from those constants the per-interval search
    has zero error at every step, so it must keep them (this checks the state chaining)."""
    W, _, _ = throw
    T = 40
    C_const = np.tile([[0.3], [0.2]], (1, T))
    # the arm moves from the model's keyframe pose (= q_t[0], the default start)
    q_t = simulate.simulate(arm, simulate.activations_from_synergies(W, C_const)).q
    res = stepwise.optimise_stepwise(arm, W, C_const, np.arange(T), q_t)
    np.testing.assert_array_equal(res.C_raw, C_const)
    np.testing.assert_allclose(res.q_raw, q_t, atol=1e-12)
    assert min(res.r2_raw.values()) > 0.999999
    np.testing.assert_allclose(res.C, np.clip(activation.apply_filter(res.C_raw, initial="steady"), 0, 1))


def test_stepwise_tracks_like_the_thesis(arm, throw):
    """Direct activations (the thesis's model): the per-step search itself tracks closely;
    the filtered curves are smoother than the raw ones."""
    W, C, q_t = throw
    C0 = perturbed(C)
    res = stepwise.optimise_stepwise(arm, W, C0, np.arange(C.shape[1]), q_t)
    assert min(res.r2_raw.values()) >= 0.95, res.r2_raw
    assert min(res.r2_before.values()) < 0.9
    rough = lambda X: np.abs(np.diff(X, 2, axis=1)).mean()  # noqa: E731
    assert rough(res.C) < 0.5 * rough(res.C_raw)
    assert set(res.r2_after_mujoco) == set(res.r2_after)


def test_stepwise_improves_each_step_and_cancels(arm, throw):
    W, C, q_t = throw
    T = 60
    C0 = perturbed(C)[:, :T]
    res = stepwise.optimise_stepwise(arm, W, C0, np.arange(T), q_t[:T])
    assert res.C_raw.shape == (2, T) and res.C_raw.min() >= 0 and res.C_raw.max() <= 1
    assert res.evaluations > 2 * (T - 1)
    # the first interval's error is no worse than that of the initial coefficients
    sim0 = simulate.simulate(arm, simulate.activations_from_synergies(W, C0), q0=q_t[0]).q
    assert np.abs(res.q_raw[1] - q_t[1]).sum() <= np.abs(sim0[1] - q_t[1]).sum() + 1e-15
    calls = []
    C0_copy = C0.copy()
    with pytest.raises(Cancelled):
        stepwise.optimise_stepwise(arm, W, C0, np.arange(T), q_t[:T],
                                   cancel=lambda: calls.append(1) or len(calls) > 5)
    assert len(calls) == 6
    np.testing.assert_array_equal(C0, C0_copy)


# --- cross-correlation --------------------------------------------------------------------
def test_xcorr_peak_and_lag():
    t = np.arange(200.0)
    c = np.exp(-0.5 * ((t - 100) / 12) ** 2)
    late = np.exp(-0.5 * ((t - 107) / 12) ** 2)
    p = xcorr.xcorr_peak(c, late, RATE_HZ)
    assert p["lag_s"] == pytest.approx(0.07) and p["peak"] == pytest.approx(1.0, abs=1e-6)
    assert p["lag_fraction"] == pytest.approx(7 / 200)
    same = xcorr.xcorr_report(np.stack([c, late]), np.stack([c, late]))
    assert same["lag_s"] == [0.0, 0.0] and same["peak"] == pytest.approx([1.0, 1.0])
    wide = xcorr.xcorr_peak(c, np.exp(-0.5 * ((t - 100) / 30) ** 2))
    assert wide["peak"] < 0.95 and wide["lag_s"] == 0.0


# --- the headless verb ----------------------------------------------------------------------
def test_optimise_verb_writes_table_and_xcorr(tmp_path, capsys):
    import json

    from synergist import cli

    out = tmp_path / "opt.json"
    assert cli.main(["optimise", "--method", "both", "--no-adapt", "--out", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert [r["stage"][:14] for r in rep["table_4_2"]] == ["initial synerg", "initial synerg",
                                                           "after c_i opti", "after c_i opti"]
    kf, sw = rep["keyframes"], rep["stepwise"]
    assert min(kf["r2_after"].values()) >= 0.99 and kf["seconds"] > 0
    assert min(kf["r2_before"].values()) < 0.9
    for r in (kf, sw):
        assert len(r["xcorr_peak"]) == rep["n_synergies"] == 2 == len(r["xcorr"]["r"])
        assert all(0 < p <= 1 + 1e-9 for p in r["xcorr_peak"])
        assert len(r["xcorr"]["lags_s"]) == 2 * rep["n_frames"] - 1
    # the start is the planted curves 80 ms late: the new c_1 peaks about 80 ms earlier
    assert kf["xcorr_lag"][0] == pytest.approx(-0.08, abs=0.021)
    assert rep["seed"] == 0 and "keyframes" in capsys.readouterr().out
    assert cli.main(["optimise", "--no-adapt", "--key-step", "0"]) == 1
    err = capsys.readouterr().err.strip()
    assert "key step" in err and "\n" not in err


def test_shared_optimise_coefficients_keeps_c_close_to_the_given_dense_curves(arm, throw):
    """workflows.reoptimise.optimise_coefficients (Blender's Optimise and `optimise --blend`): the
    keyframe method's regularisation reference is the given dense C, not the start keys' curve."""
    from synergist.workflows import reoptimise

    W, C, q_t = throw
    T = C.shape[1]
    C0 = perturbed(C, seed=3)
    kf = every(10, T)
    idx = np.arange(0, T, 5)
    st = optimise.OptimiseSettings(max_iter=3, reg_orig=1.0)
    res = reoptimise.optimise_coefficients(arm, W, C0, np.broadcast_to(kf, (2, kf.size)), C0[:, kf], idx,
                                           q_t[idx], st, method="KEYFRAMES", q0=q_t[0])
    dense = optimise.optimise_keys(arm, W, kf, C0[:, kf], idx, q_t[idx], st, n_frames=T, C_orig=C0, q0=q_t[0])
    keyed = optimise.optimise_keys(arm, W, kf, C0[:, kf], idx, q_t[idx], st, n_frames=T, q0=q_t[0])
    np.testing.assert_array_equal(res.key_values, dense.key_values)
    assert np.abs(res.key_values - keyed.key_values).max() > 1e-4
    with pytest.raises(SynergistError, match="unknown method"):
        reoptimise.optimise_coefficients(arm, W, C0, kf, C0[:, kf], idx, q_t[idx], st, method="newton")
