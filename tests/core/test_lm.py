"""sim/lm.py: mujoco.minimize's Levenberg-Marquardt with trial points evaluated ahead gives
mujoco.minimize's iterates bit for bit, in fewer residual calls (bpy-free)."""

import mujoco.minimize as mjmin
import numpy as np
import pytest

from synergist.sim import lm


def _problem(seed):
    """A bounded, badly scaled, nonlinear least-squares problem on which the LM rejects points."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(30, 8)) * np.logspace(0, 2, 8)[None]
    b = rng.normal(size=30)
    calls = []

    def residual(X):
        X = np.asarray(X, dtype=float)
        calls.append(X.shape[1])
        out = np.empty((30, X.shape[1]))
        for j in range(X.shape[1]):
            x = X[:, j]
            out[:, j] = np.sin(3.0 * (A @ x)) + 0.3 * (A @ x) ** 2 - b
        return out

    def jacobian(x, r):
        x = np.asarray(x, dtype=float).ravel()
        z = A @ x
        return (3.0 * np.cos(3.0 * z) + 0.6 * z)[:, None] * A

    return residual, jacobian, calls, rng.uniform(-0.2, 0.2, 8)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("ahead", [1, 2, 3])
def test_the_iterates_are_mujoco_minimizes_bit_for_bit(seed, ahead):
    residual, jacobian, calls, x0 = _problem(seed)
    bounds = [np.full(8, -0.5), np.full(8, 0.5)]
    seen = []
    x_ref, tr_ref = mjmin.least_squares(x0, residual, bounds=bounds, jacobian=jacobian, max_iter=40,
                                        verbose=mjmin.Verbosity.SILENT, mu_factor=10.0 ** 0.1,
                                        iter_callback=lambda t: seen.append(len(t)))
    n_ref = len(calls)
    calls.clear()
    got = []
    x, tr = lm.least_squares(x0, residual, bounds, jacobian, max_iter=40, ahead=ahead,
                             iter_callback=lambda t: got.append(len(t)))
    assert np.array_equal(x, x_ref)
    assert len(tr) == len(tr_ref) and got == seen
    for a, b in zip(tr, tr_ref):
        assert np.array_equal(a.candidate, b.candidate)
        assert a.objective == b.objective and a.regularizer == b.regularizer and a.reduction == b.reduction
    assert sum(calls) >= n_ref  # every point mujoco.minimize tried, and the speculative ones
    if ahead == 1:
        assert len(calls) == n_ref
    rejected = sum(calls) - (len(tr_ref) - 1) - 1
    if ahead > 1 and rejected > 3:
        assert len(calls) < n_ref  # fewer residual calls: the rejected rungs were batched


def test_a_climb_from_no_regularisation_takes_fewer_calls():
    residual, jacobian, calls, x0 = _problem(5)
    bounds = [np.full(8, -0.5), np.full(8, 0.5)]
    mjmin.least_squares(x0, residual, bounds=bounds, jacobian=jacobian, max_iter=10,
                        verbose=mjmin.Verbosity.SILENT)
    n_ref = len(calls)
    calls.clear()
    lm.least_squares(x0, residual, bounds, jacobian, max_iter=10, ahead=2)
    assert n_ref > 12 and len(calls) <= 0.75 * n_ref
