"""sim/solver.py: Broyden Jacobians and the trust-region solve (no rollouts: small analytic problems)."""

import numpy as np
import pytest
from scipy.optimize import least_squares

from synergist.sim import solver


def _problem(seed=0, m=30, n=6):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(m, n))
    b = rng.normal(size=m)

    def residual(X):  # mujoco.minimize's convention: (n x B) -> (m x B); mildly nonlinear
        X = np.asarray(X, dtype=float).reshape(n, -1)
        return A @ X + 0.1 * np.sin(X).sum(axis=0)[None] - b[:, None]

    def jac(x, r):
        return A + 0.1 * np.cos(x)[None, :].repeat(m, axis=0)

    return A, b, residual, jac


def test_trust_region_reaches_scipys_bounded_solution_and_keeps_max_iter():
    _, _, residual, jac = _problem()
    n = 6
    lo, hi = np.full(n, -0.2), np.full(n, 0.15)
    x, trace = solver.trust_region(np.zeros(n), residual, (lo, hi), jac, max_iter=50)
    ref = least_squares(lambda v: residual(v[:, None])[:, 0], np.zeros(n), jac=lambda v: jac(v, None),
                        bounds=(lo, hi), method="trf", xtol=1e-12, ftol=1e-12, gtol=1e-12).x
    np.testing.assert_allclose(x, ref, atol=1e-6)
    assert np.all(x >= lo) and np.all(x <= hi) and np.any(np.isclose(x, lo) | np.isclose(x, hi))
    # the trace's objectives are the residual's at each step's start, and never rise
    obj = [t.objective for t in trace]
    r0 = residual(np.zeros((n, 1)))[:, 0]
    assert obj[0] == pytest.approx(float(r0 @ r0)) and all(b <= a + 1e-12 for a, b in zip(obj, obj[1:]))
    # at most max_iter steps
    x2, trace2 = solver.trust_region(np.zeros(n), residual, (lo, hi), jac, max_iter=2)
    assert len(trace2) == 3 and np.array_equal(x2, trace2[-1].candidate)
    x0, trace0 = solver.trust_region(np.full(n, 9.0), residual, (lo, hi), jac, max_iter=0)
    np.testing.assert_array_equal(x0, hi)  # clipped into the box, no step
    assert len(trace0) == 1


def test_trust_region_stops_where_the_callback_says_converged():
    _, _, residual, jac = _problem(1)
    n = 6
    seen = []

    def cb(trace):
        seen.append(len(trace))
        if len(trace) == 3:
            solver.stop(trace)

    with pytest.raises(solver.Converged) as done:
        solver.trust_region(np.zeros(n), residual, (np.full(n, -5.0), np.full(n, 5.0)), jac, 20, cb)
    assert seen == [2, 3] and done.value.x.shape == (n,)


def test_broyden_refreshes_on_schedule_and_meets_the_secant_condition():
    A, b, residual, jac = _problem(2)
    calls = []

    def fresh(x, r):
        calls.append(x.copy())
        return jac(x, r)

    J = solver.Broyden(fresh, refresh=3)
    xs = [np.zeros(6), np.full(6, 0.1), np.full(6, 0.25) * np.arange(6), np.ones(6), np.full(6, -0.2)]
    Js = [J(x, residual(x[:, None])[:, 0]) for x in xs]
    assert len(calls) == 2 and J.fresh_calls == 2  # fresh at calls 1 and 4
    np.testing.assert_array_equal(calls[1], xs[3])
    for k in (1, 2, 4):  # the updated ones map the step just taken onto the residual's change
        dx = xs[k] - xs[k - 1]
        dr = residual(xs[k][:, None])[:, 0] - residual(xs[k - 1][:, None])[:, 0]
        np.testing.assert_allclose(Js[k] @ dx, dr, atol=1e-10)
    with pytest.raises(ValueError, match="refresh = 0"):
        solver.Broyden(fresh, 0)
