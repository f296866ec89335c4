"""Normalised cross-correlation of coefficient curves against lag (thesis Fig 4.15, Tables 3.6-3.7).

The definition and its lag sign are ``analysis/metrics.py``'s (the one for every caller):
r(k) = sum_n c(n) c_new(n + k) / sqrt(sum c^2 sum c_new^2), MATLAB's ``'coeff'``
normalisation without mean removal (the curves are non-negative activations). **A positive
lag k means c_new is c delayed by k samples.** This module gives the lags in s at
``rate_hz`` and the peak with the lag also as a fraction of the signal length (the thesis's
delay / length).
"""

import numpy as np

from ..analysis import metrics
from ..errors import SynergistError


def xcorr(c, c_new, rate_hz=100.0):
    """Return ``(lags_s, r)`` for two equally long 1-D curves sampled at ``rate_hz`` (Hz)."""
    x = np.asarray(c, dtype=float)
    y = np.asarray(c_new, dtype=float)
    if x.ndim != 1 or x.shape != y.shape or x.size == 0:
        raise SynergistError(f"xcorr: curves of shapes {x.shape} and {y.shape} must be equally "
                             "long 1-D arrays")
    lags, r = metrics.xcorr(x, y)
    return lags / float(rate_hz), r


def xcorr_peak(c, c_new, rate_hz=100.0):
    """Peak of :func:`xcorr`: dict with ``peak`` (dimensionless), ``lag_s`` (s) and
    ``lag_fraction`` (delay / signal length, as in the thesis)."""
    xcorr(c, c_new, rate_hz)  # shape checks
    p = metrics.xcorr_peak(c, c_new, rate_hz=rate_hz)
    return {"peak": p["peak"], "lag_s": p["lag_s"], "lag_fraction": p["lag_fraction"]}


def xcorr_report(C, C_new, rate_hz=100.0):
    """Per-synergy peaks for C, C_new (N x T): lists ``peak``, ``lag_s``, ``lag_fraction``."""
    C = np.atleast_2d(np.asarray(C, dtype=float))
    C_new = np.atleast_2d(np.asarray(C_new, dtype=float))
    if C.shape != C_new.shape:
        raise SynergistError(f"xcorr: coefficient matrices {C.shape} and {C_new.shape} differ")
    peaks = [xcorr_peak(a, b, rate_hz) for a, b in zip(C, C_new)]
    return {key: [p[key] for p in peaks] for key in ("peak", "lag_s", "lag_fraction")}
