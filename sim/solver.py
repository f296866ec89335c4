"""The least-squares solves' shared parts (bpy-free): one convergence signal, Broyden Jacobians,
and a trust-region solver for residuals that cost a rollout each.

``mujoco.minimize.least_squares`` (and :func:`trust_region`) stops on its own tolerances (``xtol``, ``gtol``) or at
``max_iter``. The optimisers (``sim/thesis/optimise.py``, ``sim/myoarm/optimise.py``,
``sim/direct.py``) stop it earlier, from its ``iter_callback``, once the objective has stopped
decreasing (:func:`stalled`): the callback raises :class:`Converged` with the latest candidate
and the caller takes that candidate as the solution ("converged after N iterations").
"""

from typing import NamedTuple

import numpy as np


class Converged(Exception):
    """Raised by an iteration callback to stop the solver; ``x`` (1-D float array, a copy) is
    the candidate it accepts."""

    def __init__(self, x):
        super().__init__("converged")
        self.x = np.array(x, dtype=float).ravel()


def stalled(trace, ftol, atol=0.0, window=3):
    """Whether the objective of ``trace`` (``mujoco.minimize``'s iteration trace) fell by at
    most ``max(ftol * objective, atol)`` at each of its last ``window - 1`` iterations (False
    while the trace is shorter than ``window``)."""
    obj = [float(t.objective) for t in trace[-window:]]
    return len(obj) == window and all(a - b <= max(ftol * a, atol) for a, b in zip(obj[:-1], obj[1:]))


def stop(trace):
    """Raise :class:`Converged` with the latest candidate of ``trace``."""
    raise Converged(trace[-1].candidate)


class Broyden:
    """A Jacobian callback for ``mujoco.minimize.least_squares`` (``jacobian=``): a fresh one
    from ``fresh(x, r)`` (e.g. difference columns) at the first call and every ``refresh``
    calls, Broyden's rank-one update from the step just taken in between (no rollouts)::

        J <- J + (dr - J dx) dx^T / (dx^T dx)

    ``refresh`` 1: always fresh. ``fresh_calls`` counts the fresh ones."""

    def __init__(self, fresh, refresh):
        if not isinstance(refresh, int) or refresh < 1:
            raise ValueError(f"refresh = {refresh!r} must be an integer >= 1")
        self.fresh, self.refresh = fresh, refresh
        self.J = self.x = self.r = None
        self.age = 0
        self.fresh_calls = 0
        self._primed = False

    def prime(self, J, age=0):
        """Start from ``J`` (e.g. a previous solve's last Jacobian, ``age`` iterations old): the
        next call returns it as it is, and the refresh schedule counts from ``age``."""
        self.J, self.age, self.x, self.r = np.asarray(J, dtype=float), int(age), None, None
        self._primed = True

    def __call__(self, x, r):
        x = np.asarray(x, dtype=float).ravel()
        r = np.asarray(r, dtype=float).ravel()
        if self._primed:
            self._primed = False
            self.x, self.r = x.copy(), r.copy()
            return self.J
        if self.J is None or self.age + 1 >= self.refresh:
            self.J, self.age = np.asarray(self.fresh(x, r), dtype=float), 0
            self.fresh_calls += 1
        else:
            dx, dr = x - self.x, r - self.r
            nn = float(dx @ dx)
            if nn > 0:
                self.J = self.J + np.outer(dr - self.J @ dx, dx) / nn
            self.age += 1
        self.x, self.r = x.copy(), r.copy()
        return self.J


class Step(NamedTuple):
    """One entry of :func:`trust_region`'s trace (the fields :func:`stalled` and :func:`stop` read,
    as in ``mujoco.minimize.IterLog``): the point at an iteration's start and its objective."""
    candidate: np.ndarray
    objective: float


class _MaxIter(Exception):
    pass


def trust_region(x0, residual, bounds, jacobian, max_iter, iter_callback=None):
    """Box-bounded least squares by ``scipy.optimize.least_squares`` (trust-region reflective,
    column scaling from the Jacobian), for residuals whose every evaluation is a rollout.

    Why, beside ``mujoco.minimize.least_squares``: its Levenberg-Marquardt starts with no
    regularisation and raises it by ``mu_factor`` after each rejected trial point, from 1e-6; on
    MyoArm's short marching windows about ten trial rollouts per iteration were rejected
    (bench/myoarm.py's real clip: 528 of the march's 582 rollout calls), where the trust region
    rejects one or two. (On whole pitches the LM's fine ladder found better minima: it stays
    the global solve there, ``sim/myoarm/optimise.py``.)

    ``residual(X)`` maps (n x B) to (m x B) (mujoco.minimize's convention); ``bounds`` (lower,
    upper) (n,) each; ``jacobian(x, r)`` -> (m x n) (e.g. :class:`Broyden`); at most ``max_iter``
    steps; ``iter_callback(trace)`` after each step, with a list of :class:`Step` (it may raise
    :class:`Converged`, which propagates, or anything else). Returns (x, trace)."""
    from scipy.optimize import least_squares

    lo, hi = (np.asarray(b, dtype=float).ravel() for b in bounds)
    x0 = np.clip(np.asarray(x0, dtype=float).ravel(), lo, hi)
    trace = []
    if max_iter <= 0:
        r = np.asarray(residual(x0[:, None]), dtype=float)[:, 0]
        return x0, [Step(x0.copy(), float(r @ r))]
    last = {}

    def fun(x):
        key = x.tobytes()
        if key not in last:
            last.clear()
            last[key] = np.asarray(residual(x[:, None]), dtype=float)[:, 0]
        return last[key]

    def jac(x):
        r = fun(x)
        trace.append(Step(x.copy(), float(r @ r)))
        if len(trace) > 1 and iter_callback is not None:
            iter_callback(trace)
        if len(trace) > max_iter:
            raise _MaxIter()
        return jacobian(x, r)

    try:
        x = least_squares(fun, x0, jac=jac, bounds=(lo, hi), method="trf", x_scale="jac",
                          ftol=1e-10, xtol=1e-10, gtol=1e-12, max_nfev=20 * (max_iter + 1)).x
    except _MaxIter:
        x = trace[-1].candidate
    return np.asarray(x, dtype=float).copy(), trace
