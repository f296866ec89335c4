"""The one convergence signal of the least-squares solves (bpy-free).

``mujoco.minimize.least_squares`` stops on its own tolerances (``xtol``, ``gtol``) or at
``max_iter``. The optimisers (``sim/thesis/optimise.py``, ``sim/myoarm/optimise.py``,
``sim/direct.py``) stop it earlier, from its ``iter_callback``, once the objective has stopped
decreasing (:func:`stalled`): the callback raises :class:`Converged` with the latest candidate
and the caller takes that candidate as the solution ("converged after N iterations").
"""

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
