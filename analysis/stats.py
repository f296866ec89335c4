"""Study statistics of the thesis's Chapter 3 (bpy-free).

- :func:`energy`: the average energy of each combination coefficient over the trials of one
  condition, Eq 3.8: E_i = sum_n |c_i(t_n)|^2 / Ntrials (samples of all trials summed).
- :func:`xcorr`, :func:`xcorr_peak`: normalised cross-correlation against lag, and its peak with
  the lag as a fraction of the signal length (delay / length, Tables 3.6-3.8); the definition
  and the lag sign (positive: the second signal is later) are ``analysis/metrics.py``'s.
- :func:`time_normalise`: resample a trial to a fixed number of points (0..100 % of the throw).
- :func:`ranksum`, :func:`ranksum_pairs`: Wilcoxon rank-sum tests between conditions.
"""

import itertools

import numpy as np
from scipy import stats

from ..errors import SynergistError
from . import metrics


def energy(trials):
    """Eq 3.8 for one condition.

    ``trials``: a list of coefficient arrays, each N x T_k (synergies x samples) or T_k
    (one synergy). Returns E (N,) = sum over all samples of all trials of c^2, / Ntrials.
    """
    if len(trials) == 0:
        raise SynergistError("energy: no trials given")
    arrs = [np.atleast_2d(np.asarray(c, dtype=float)) for c in trials]
    n = arrs[0].shape[0]
    for k, c in enumerate(arrs):
        if c.shape[0] != n:
            raise SynergistError(f"energy: trial {k} has {c.shape[0]} synergies, expected {n}")
    total = sum(np.sum(c * c, axis=1) for c in arrs)
    return total / len(arrs)


def time_normalise(x, points=101):
    """Resample ``x`` (..., T) linearly onto ``points`` samples spanning 0..100 % of the trial."""
    x = np.asarray(x, dtype=float)
    t = x.shape[-1]
    if t < 2:
        raise SynergistError(f"time_normalise: a trial needs at least 2 samples, got {t}")
    src = np.linspace(0.0, 1.0, t)
    dst = np.linspace(0.0, 1.0, int(points))
    flat = x.reshape(-1, t)
    out = np.stack([np.interp(dst, src, row) for row in flat])
    return out.reshape(x.shape[:-1] + (int(points),))


def xcorr(x, y, demean=False):
    """Normalised cross-correlation of two 1-D signals: ``(lags, r)``, lags in samples.

    ``analysis.metrics.xcorr`` (the one definition): r(k) = sum_n x(n) y(n+k) /
    sqrt(sum x^2 sum y^2), r = 1 at lag 0 for proportional signals; **a positive lag k means y
    is x delayed by k samples**. ``demean=True`` removes the means first (Pearson-style).
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if x.size < 2 or y.size < 2:
        raise SynergistError("xcorr: signals need at least 2 samples")
    return metrics.xcorr(x, y, demean=demean)


def xcorr_peak(x, y, demean=False):
    """Peak normalised cross-correlation and its lag as a fraction of the signal length.

    Returns (corr, lag_fraction) where lag_fraction = lag_samples / max(len(x), len(y)),
    signed as in :func:`xcorr` (positive: y later; the "delay / signal length" of Tables 3.6-3.8).
    """
    xcorr(x, y, demean)  # size checks
    p = metrics.xcorr_peak(x, y, demean=demean)
    return p["peak"], p["lag_fraction"]


def xcorr_pairs(curves, demean=False):
    """Peak cross-correlation between every pair of labelled curves.

    ``curves``: dict label -> 1-D signal (in the given order). Returns a dict
    "a|b" -> {"corr": float, "lag": float} for each pair a before b (lag > 0: b later than a).
    """
    out = {}
    for a, b in itertools.combinations(list(curves), 2):
        corr, lag = xcorr_peak(curves[a], curves[b], demean=demean)
        out[f"{a}|{b}"] = {"corr": corr, "lag": lag}
    return out


def mean_sd(values):
    """(mean, sample SD) of a sequence; SD is 0 for a single value."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        raise SynergistError("mean_sd: no values")
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def ranksum(a, b):
    """Wilcoxon rank-sum test (scipy.stats.ranksums, two-sided). Returns (z statistic, p).

    z > 0 when ``a`` tends to be larger than ``b``.
    """
    a = np.asarray(a, dtype=float).ravel()
    b = np.asarray(b, dtype=float).ravel()
    if a.size < 2 or b.size < 2:
        raise SynergistError(f"ranksum: each group needs at least 2 values, got {a.size} and {b.size}")
    res = stats.ranksums(a, b)
    return float(res.statistic), float(res.pvalue)


def ranksum_pairs(groups, alpha=0.05):
    """Rank-sum tests between every pair of labelled groups (e.g. condition -> values).

    Returns "a|b" -> {"z": float, "p": float, "significant": bool} for each pair a before b;
    z > 0 means b's values are larger (the increase from a to b).
    """
    out = {}
    for a, b in itertools.combinations(list(groups), 2):
        z, p = ranksum(groups[b], groups[a])
        out[f"{a}|{b}"] = {"z": z, "p": p, "significant": bool(p < alpha)}
    return out
