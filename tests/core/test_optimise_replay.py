"""OptResult.q is the plain forward simulation of OptResult.C (sim/thesis/optimise.py), whatever happened around it.

A report had OptResult.q differ from sim.thesis.simulate.simulate(model, activations_from_synergies(W,
OptResult.C), q0, qd0) by 0.41 rad after "converged after 21 iterations". The caller had clipped C to
[0, 1] before re-simulating; C lives in [0, c_max_i] (c_max_i = 1 / max_j W_ji >= 1), so that clip
changes the motion. These tests replay results exactly on several cases (early convergence, sparse
targets with the default start pose, C above 1, no improvement) and check that nothing the caller
changes in place during or between runs reaches a result.
"""

import dataclasses

import numpy as np
import pytest

from synergist.sim.thesis import description, model, optimise, simulate

from perturb import every, perturbed

RATE_HZ = 100.0


# arm, throw: tests/core/conftest.py


def replay(arm, W, res, C=None):
    a = simulate.activations_from_synergies(W, res.C if C is None else C)
    return simulate.simulate(arm, a, RATE_HZ, q0=res.q0, qd0=res.qd0).q


@pytest.mark.parametrize("seed, step, ftol, qd0", [(1, 1, 0.9, None), (2, 10, 1e-3, None),
                                                    (3, 4, 1e-3, (0.5, -0.3, 0.2))])
def test_result_motion_replays_exactly(arm, throw, seed, step, ftol, qd0):
    W, C, q_t = throw
    T = C.shape[1]
    kf, idx = every(10, T), np.arange(0, T, step)
    st = optimise.OptimiseSettings(max_iter=6, ftol=ftol, seed=seed)
    res = optimise.optimise_keys(arm, W, kf, perturbed(C, seed)[:, kf], idx, q_t[idx], st, rate_hz=RATE_HZ, qd0=qd0)
    if seed == 1:  # a loose ftol: stops early through the convergence test
        assert res.message.startswith("converged after") and res.iterations < st.max_iter, res.message
    assert res.objective_after < res.objective_before
    np.testing.assert_array_equal(res.q0, q_t[0])  # frame 0 keyed: the default start is its target
    np.testing.assert_array_equal(res.qd0, np.zeros(3) if qd0 is None else qd0)
    np.testing.assert_array_equal(res.q, replay(arm, W, res))


def test_coefficients_above_one_replay_and_must_not_be_clipped(arm, throw):
    """With W's columns peaking at 0.5, reaching the planted motion needs c up to 2 x the planted c."""
    W, C, q_t = throw
    T = C.shape[1]
    Wh = 0.5 * W / W.max(axis=0)
    kf = every(10, T)
    start = np.clip(C / W.max(axis=0)[:, None] * 2.0, 0.0, 1.0)  # keys capped at 1: too weak
    st = optimise.OptimiseSettings(max_iter=8)
    res = optimise.optimise_keys(arm, Wh, kf, start[:, kf], np.arange(T), q_t, st, rate_hz=RATE_HZ)
    np.testing.assert_allclose(res.c_max, 2.0)
    assert res.C.max() > 1.05 and res.C.max() <= 2.0 and res.key_values.max() > 1.0
    np.testing.assert_array_equal(res.q, replay(arm, Wh, res))
    clipped = replay(arm, Wh, res, np.clip(res.C, 0.0, 1.0))
    assert np.abs(clipped - res.q).max() > 0.05  # the reported pitfall: clipping C is another motion


def test_no_improvement_keeps_the_start_and_replays(arm, throw):
    W, C, q_t = throw
    T = C.shape[1]
    kf = every(10, T)
    st = optimise.OptimiseSettings(max_iter=0)
    res = optimise.optimise_keys(arm, W, kf, C[:, kf], np.arange(0, T, 5), q_t[::5], st, rate_hz=RATE_HZ)
    np.testing.assert_array_equal(res.key_values, C[:, kf])
    np.testing.assert_array_equal(res.q, replay(arm, W, res))


def test_inputs_changed_in_place_do_not_reach_the_result(arm, throw):
    """The caller's arrays (W, targets, q0, qd0, C_orig) mutated during the run and other simulations
    between the solver's evaluations change nothing: same result as an undisturbed run."""
    W, C, q_t = throw
    T = C.shape[1]
    kf, idx = every(10, T), np.arange(0, T, 2)
    st = optimise.OptimiseSettings(max_iter=4)
    C0 = perturbed(C, 5)
    args = dict(rate_hz=RATE_HZ, C_orig=C0.copy(), q0=q_t[0].copy(), qd0=np.array([0.2, 0.0, -0.1]))
    calm = optimise.optimise_keys(arm, W.copy(), kf, C0[:, kf], idx, q_t[idx].copy(), st, **args)

    W_m, tq_m = W.copy(), q_t[idx].copy()
    kw = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in args.items()}
    wide = model.build_model(description.with_moment_arms(description.default_description()))
    u = np.full((T, 6), 0.3)

    def meddle(fraction, msg):
        for arr in (W_m, tq_m, kw["C_orig"], kw["q0"], kw["qd0"]):
            arr *= 0.9
        simulate.simulate_batch(arm, np.stack([u, u[::-1]]), RATE_HZ, q0=[1.0, 0.5, 0.0], threads=2)
        simulate.simulate(wide, u, RATE_HZ)

    res = optimise.optimise_keys(arm, W_m, kf, C0[:, kf], idx, tq_m, st, progress=meddle, **kw)
    assert not np.array_equal(W_m, W)  # the meddling happened
    np.testing.assert_array_equal(res.C, calm.C)
    np.testing.assert_array_equal(res.q, calm.q)
    np.testing.assert_array_equal(res.q0, q_t[0])
    np.testing.assert_array_equal(res.q, replay(arm, W, res))
    assert res.message == calm.message and res.iterations == calm.iterations


def test_cached_evaluations_are_read_only(arm, throw):
    W, C, q_t = throw
    T = C.shape[1]
    kf = every(20, T)
    prob = optimise.KeyProblem(arm, W, kf, C[:, kf], np.arange(T), q_t, rate_hz=RATE_HZ)
    x = prob.x0()
    ev = prob.evaluate(x)
    x[0] += 0.1  # the solver's vector changing afterwards does not change the cached keys
    assert prob.evaluate(prob.x0()) is ev and ev["values"][0, 0] == pytest.approx(C[0, kf[0]])
    with pytest.raises(ValueError):
        ev["q"][0, 0] = 1.0
