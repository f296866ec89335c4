"""The one definition of each fit metric and of cross-correlation (bpy-free).

Every r^2, VAF and cross-correlation in Synergist comes from here (the simulation's r^2 per
DoF, the optimisers', the Blender Simulate panel's, the NMF quality, the study tables and
the optimise report), so that they agree on every input.

**r^2** (coefficient of determination, thesis Eq 2.12 with SS_tot about the mean)::

    r2 = 1 - SSE / SST,   SSE = sum (pred - target)^2,   SST = sum (target - mean(target))^2

with the mean of ``target`` taken over the same elements as the sums (``axis=None``: the
grand mean of every element, as musclesyneRgies does for the NMF; ``axis=0``: one value per
column, e.g. per DoF of a T x 3 trajectory; ``axis=1``: per row, e.g. per muscle).
:func:`r2_from_sse` is the same r^2 when only SSE is known (a solver's cost, e.g. the thesis
arm's adaptation per DoF).

**VAF** (variance accounted for, about zero)::

    vaf = 1 - SSE / sum target^2

**Constant target** (SST = 0 for r^2, an all-zero target for VAF): the ratio is undefined;
the value is **1.0 when SSE = 0** (a perfect fit) **and 0.0 otherwise** (no better than the
constant itself), scikit-learn's ``r2_score(force_finite=True)`` convention. It is finite, so
it survives JSON, and it never raises: a DoF held still in the target (e.g. a wrist keyed at
one angle) gets 1.0 only when the simulation holds it exactly.

**Cross-correlation** (MATLAB ``xcorr(..., 'coeff')`` normalisation, no mean removal unless
``demean``)::

    r(k) = sum_n x(n) y(n + k) / sqrt(sum x^2 sum y^2),   k = -(len(x) - 1) .. len(y) - 1

**Lag sign: a positive lag k means y is x delayed by k samples** (y(n) ~ x(n - k): y comes
later). r = 1 at lag 0 for proportional signals. A signal that is all zero correlates 0 at
every lag (no error: an optimiser may switch a synergy off). :func:`xcorr_peak` picks the
largest r, ties going to the smallest |lag|, and also gives the lag as a fraction of the
signal length (delay / length, the thesis's Tables 3.6-3.8 and Fig 4.15).
"""

import numpy as np
from scipy import signal

from ..errors import SynergistError


def _pair(pred, target, what):
    p = np.asarray(pred, dtype=float)
    t = np.asarray(target, dtype=float)
    if p.shape != t.shape:
        raise SynergistError(f"{what}: prediction {p.shape} and target {t.shape} differ in shape")
    if p.size == 0:
        raise SynergistError(f"{what}: no samples")
    return p, t


def _ratio(sse, ref):
    """1 - sse / ref elementwise, with the constant-target convention of the module doc."""
    sse, ref = np.asarray(sse, dtype=float), np.asarray(ref, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(ref > 0, 1.0 - sse / np.where(ref > 0, ref, 1.0), np.where(sse == 0, 1.0, 0.0))
    return float(out) if out.ndim == 0 else out


def r2(pred, target, axis=None):
    """1 - SSE / SST about the target's mean (module doc). ``axis=None``: one float over every
    element (grand mean); ``axis=k``: an array, one value per slice along the other axes."""
    p, t = _pair(pred, target, "r2")
    d = t - t.mean(axis=axis, keepdims=axis is not None)
    e = p - t
    return _ratio(np.sum(e * e, axis=axis), np.sum(d * d, axis=axis))


def r2_from_sse(sse, target, axis=None):
    """r^2 of a prediction known only by its SSE (e.g. a solver's cost, sum of squared
    residuals) against ``target``: 1 - sse / SST about the target's mean, with the
    constant-target rule of the module doc (``axis`` as in :func:`r2`)."""
    t = np.asarray(target, dtype=float)
    if t.size == 0:
        raise SynergistError("r2: no samples")
    d = t - t.mean(axis=axis, keepdims=axis is not None)
    return _ratio(sse, np.sum(d * d, axis=axis))


def vaf(pred, target, axis=None):
    """1 - SSE / sum target^2 (variance accounted for about zero; module doc)."""
    p, t = _pair(pred, target, "vaf")
    e = p - t
    return _ratio(np.sum(e * e, axis=axis), np.sum(t * t, axis=axis))


def r2_columns(pred, target, names):
    """{name: r^2} of each column of ``pred`` vs ``target`` (T x len(names))."""
    p, t = _pair(pred, target, "r2")
    if p.ndim != 2 or p.shape[1] != len(names):
        raise SynergistError(f"r2: arrays {p.shape} must be T x {len(names)} ({', '.join(names)})")
    vals = np.atleast_1d(r2(p, t, axis=0))
    return {name: float(v) for name, v in zip(names, vals)}


def xcorr(x, y, demean=False):
    """``(lags, r)``: lags in samples (int array) and the normalised cross-correlation r (module
    doc; positive lag: y is x delayed). ``demean=True`` removes each signal's mean first."""
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if x.size < 1 or y.size < 1:
        raise SynergistError(f"xcorr: signals of {x.size} and {y.size} samples (need at least 1 each)")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise SynergistError("xcorr: a signal holds NaN or inf")
    if demean:
        x, y = x - x.mean(), y - y.mean()
    norm = np.sqrt(np.dot(x, x) * np.dot(y, y))
    r = signal.correlate(y, x, mode="full", method="direct")
    r = r / norm if norm > 0 else np.zeros_like(r)
    return signal.correlation_lags(y.size, x.size, mode="full"), r


def xcorr_peak(x, y, demean=False, rate_hz=None):
    """Peak of :func:`xcorr`: dict ``peak`` (dimensionless), ``lag`` (samples, positive: y is
    later), ``lag_fraction`` (lag / max(len x, len y)) and, with ``rate_hz`` (Hz), ``lag_s`` (s)."""
    lags, r = xcorr(x, y, demean)
    best = np.flatnonzero(r >= r.max() - 1e-12 * max(1.0, abs(r.max())))
    k = int(best[np.argmin(np.abs(lags[best]))])
    n = max(np.size(x), np.size(y))
    out = {"peak": float(r[k]), "lag": int(lags[k]), "lag_fraction": float(lags[k]) / n}
    if rate_hz is not None:
        out["lag_s"] = float(lags[k]) / float(rate_hz)
    return out
