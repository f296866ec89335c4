"""Normalised cross-correlation of coefficient curves against lag (thesis Fig 4.15, Tables 3.6-3.7).

r(k) = sum_n c(n) c_new(n + k) / sqrt(sum c^2 sum c_new^2), MATLAB's ``xcorr(..., 'coeff')``
(no mean removal: the curves are non-negative activations). A positive lag k means c_new is
c delayed by k samples. The thesis reports lags as delay / signal length; we give both that
fraction and the lag in s.
"""

import numpy as np
from scipy import signal

from ..errors import SynergistError


def xcorr(c, c_new, rate_hz=100.0):
    """Return ``(lags_s, r)`` for two equally long 1-D curves sampled at ``rate_hz`` (Hz)."""
    x = np.asarray(c, dtype=float)
    y = np.asarray(c_new, dtype=float)
    if x.ndim != 1 or x.shape != y.shape or x.size == 0:
        raise SynergistError(f"xcorr: curves of shapes {x.shape} and {y.shape} must be equally "
                             "long 1-D arrays")
    norm = np.sqrt(np.sum(x * x) * np.sum(y * y))
    r = signal.correlate(y, x, mode="full", method="direct")
    r = r / norm if norm > 0 else np.zeros_like(r)
    lags = signal.correlation_lags(y.size, x.size, mode="full")
    return lags / float(rate_hz), r


def xcorr_peak(c, c_new, rate_hz=100.0):
    """Peak of :func:`xcorr`: dict with ``peak`` (dimensionless), ``lag_s`` (s) and
    ``lag_fraction`` (delay / signal length, as in the thesis)."""
    lags_s, r = xcorr(c, c_new, rate_hz)
    k = int(np.argmax(r))
    n = np.asarray(c).size
    return {"peak": float(r[k]), "lag_s": float(lags_s[k]),
            "lag_fraction": float(lags_s[k] * rate_hz / n)}


def xcorr_report(C, C_new, rate_hz=100.0):
    """Per-synergy peaks for C, C_new (N x T): lists ``peak``, ``lag_s``, ``lag_fraction``."""
    C = np.atleast_2d(np.asarray(C, dtype=float))
    C_new = np.atleast_2d(np.asarray(C_new, dtype=float))
    if C.shape != C_new.shape:
        raise SynergistError(f"xcorr: coefficient matrices {C.shape} and {C_new.shape} differ")
    peaks = [xcorr_peak(a, b, rate_hz) for a, b in zip(C, C_new)]
    return {key: [p[key] for p in peaks] for key in ("peak", "lag_s", "lag_fraction")}
