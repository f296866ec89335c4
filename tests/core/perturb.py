"""Helpers the coefficient-optimisation tests share (imported by name: conftest.py puts this
folder on sys.path)."""

import numpy as np

from synergist.sim.keys import key_grid


def perturbed(C, seed=1):
    """Coefficients 80 ms late, rescaled and noisy: far from the planted ones (C: 2 x T)."""
    rng = np.random.default_rng(seed)
    out = np.roll(C, 8, axis=1) * np.array([[0.8], [1.25]]) + 0.03 * rng.standard_normal(C.shape)
    return np.clip(out, 0.0, 1.0)


def every(n, T):
    """Key frames every ``n`` samples of ``T``, and the last (``sim.keys.key_grid``)."""
    return key_grid(int(T), int(n))
