"""analysis/metrics.py: the one r^2, VAF and cross-correlation, and that every caller uses it."""

import numpy as np
import pytest

from synergist.analysis import metrics, nmf, stats
from synergist.errors import SynergistError
from synergist.sim.thesis import optimise, simulate
from synergist.sim import xcorr


def test_r2_by_hand_about_the_target_mean():
    y = np.array([1.0, 2.0, 3.0, 4.0])
    p = np.array([1.5, 2.0, 2.5, 4.0])
    sse, sst = 0.25 + 0 + 0.25 + 0, 1.5 ** 2 + 0.5 ** 2 + 0.5 ** 2 + 1.5 ** 2
    assert metrics.r2(p, y) == pytest.approx(1 - sse / sst)
    assert metrics.vaf(p, y) == pytest.approx(1 - sse / float(np.sum(y * y)))
    assert metrics.r2(y, y) == 1.0 and metrics.r2(np.full(4, y.mean()), y) == pytest.approx(0.0)
    assert metrics.r2(-y, y) < 0  # worse than the mean


def test_constant_target_has_the_documented_value():
    y = np.full(5, 0.7)
    assert metrics.r2(y, y) == 1.0
    assert metrics.r2(y + 0.01, y) == 0.0
    assert metrics.vaf(np.zeros(3), np.zeros(3)) == 1.0 and metrics.vaf(np.ones(3), np.zeros(3)) == 0.0
    q = np.column_stack([np.linspace(0, 1, 6), np.full(6, 0.3), np.linspace(1, 0, 6)])
    sim = q.copy()
    sim[:, 1] += 0.001  # the constant DoF missed by a hair
    for out in (simulate.r2(sim, q), optimise.r2_at(sim, np.arange(6), q),
                metrics.r2_columns(sim, q, ("shoulder", "elbow", "wrist"))):
        assert out == {"shoulder": 1.0, "elbow": 0.0, "wrist": 1.0}


def test_axis_grand_mean_vs_per_row():
    rng = np.random.default_rng(0)
    A = rng.random((3, 50)) + np.array([[0.0], [5.0], [10.0]])
    P = A + 0.05 * rng.standard_normal(A.shape)
    per_row = metrics.r2(P, A, axis=1)
    assert per_row.shape == (3,)
    for i in range(3):
        assert per_row[i] == pytest.approx(metrics.r2(P[i], A[i]))
    assert metrics.r2(P, A) > per_row.max()  # the grand mean makes SST (and r^2) larger here
    with pytest.raises(SynergistError, match="differ in shape"):
        metrics.r2(P[:2], A)


def test_nmf_quality_uses_the_same_definitions():
    rng = np.random.default_rng(1)
    W, C = rng.random((4, 2)), rng.random((2, 30))
    A = W @ C + 0.02 * rng.random((4, 30))
    q = nmf.quality(A, W, C)
    assert q["r2"] == pytest.approx(metrics.r2(W @ C, A))
    assert q["vaf"] == pytest.approx(metrics.vaf(W @ C, A))
    np.testing.assert_allclose(q["r2_muscle"], metrics.r2(W @ C, A, axis=1))
    np.testing.assert_allclose(q["vaf_muscle"], metrics.vaf(W @ C, A, axis=1))


def test_one_lag_sign_everywhere():
    t = np.arange(120.0)
    early = np.exp(-0.5 * ((t - 50) / 6) ** 2)
    late = np.exp(-0.5 * ((t - 58) / 6) ** 2)  # early delayed by 8 samples
    lags, r = metrics.xcorr(early, late)
    assert lags[np.argmax(r)] == 8
    assert metrics.xcorr_peak(early, late, rate_hz=100.0)["lag_s"] == pytest.approx(0.08)
    assert xcorr.xcorr_peak(early, late, 100.0)["lag_s"] == pytest.approx(0.08)  # sim/xcorr.py
    assert stats.xcorr_peak(early, late)[1] == pytest.approx(8 / 120)  # analysis/stats.py
    lags_s, r_sim = xcorr.xcorr(early, late, 100.0)
    np.testing.assert_array_equal(r_sim, r)
    np.testing.assert_array_equal(lags_s, lags / 100.0)
    # by hand at one lag: sum_n x(n) y(n + k)
    k = 3
    assert r[list(lags).index(k)] == pytest.approx(
        np.sum(early[:-k] * late[k:]) / np.sqrt(np.sum(early ** 2) * np.sum(late ** 2)))
