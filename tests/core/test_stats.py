"""Study statistics: energy (Eq 3.8), cross-correlation with lag, rank-sum tests."""

import numpy as np
import pytest

from synergist.analysis import stats
from synergist.errors import SynergistError


def test_energy_by_hand():
    # two trials of 2 synergies: E_i = (sum of squares over both trials) / 2
    c_a = np.array([[1.0, 2.0], [0.0, 1.0]])
    c_b = np.array([[3.0, 0.0, 1.0], [2.0, 2.0, 0.0]])
    e = stats.energy([c_a, c_b])
    assert e == pytest.approx([(1 + 4 + 9 + 0 + 1) / 2, (0 + 1 + 4 + 4 + 0) / 2])


def test_energy_rejects_mismatched_trials():
    with pytest.raises(SynergistError, match="trial 1"):
        stats.energy([np.ones((2, 3)), np.ones((3, 3))])


def _xcorr_loop(x, y, lag):
    # r(k) = sum_n x(n) y(n+k) / sqrt(sum x^2 sum y^2), written out (analysis/metrics.py)
    total = 0.0
    for n in range(len(x)):
        if 0 <= n + lag < len(y):
            total += x[n] * y[n + lag]
    return total / np.sqrt(np.sum(np.square(x)) * np.sum(np.square(y)))


def test_xcorr_matches_explicit_sum():
    rng = np.random.default_rng(3)
    x, y = rng.random(17), rng.random(17)
    lags, r = stats.xcorr(x, y)
    for m in (-16, -5, 0, 4, 16):
        assert r[list(lags).index(m)] == pytest.approx(_xcorr_loop(x, y, m))


def test_xcorr_peak_recovers_a_delay():
    t = np.linspace(0.0, 1.0, 100)
    x = np.exp(-0.5 * ((t - 0.4) / 0.05) ** 2)
    y = np.exp(-0.5 * ((t - 0.5) / 0.05) ** 2)  # x delayed by 10 samples: positive lag
    corr, lag = stats.xcorr_peak(x, y)
    assert lag == pytest.approx(10 / 100)
    assert corr == pytest.approx(1.0, abs=1e-3)
    corr_same, lag_same = stats.xcorr_peak(y, 2.0 * y)
    assert (corr_same, lag_same) == (pytest.approx(1.0), 0.0)
    pairs = stats.xcorr_pairs({"a": y, "b": x})  # b comes earlier than a
    assert pairs["a|b"]["lag"] == pytest.approx(-0.1)


def test_xcorr_zero_signal_correlates_zero():
    lags, r = stats.xcorr(np.zeros(5), np.ones(5))
    assert np.all(r == 0) and len(lags) == 9
    assert stats.xcorr_peak(np.zeros(5), np.ones(5)) == (0.0, 0.0)  # ties go to lag 0
    with pytest.raises(SynergistError, match="at least 2"):
        stats.xcorr([1.0], [1.0, 2.0])


def test_time_normalise_is_linear_resampling():
    x = np.array([[0.0, 1.0, 4.0]])
    out = stats.time_normalise(x, points=5)
    assert out.shape == (1, 5)
    assert out[0] == pytest.approx([0.0, 0.5, 1.0, 2.5, 4.0])


def test_ranksum_by_hand():
    # z = (R1 - n1 (n1 + n2 + 1) / 2) / sqrt(n1 n2 (n1 + n2 + 1) / 12), R1 = 1 + 2 + 3
    z, p = stats.ranksum([1, 2, 3], [4, 5, 6])
    z_hand = (6 - 3 * 7 / 2) / np.sqrt(9 * 7 / 12)
    assert z == pytest.approx(z_hand)
    from math import erf, sqrt
    assert p == pytest.approx(1 - erf(abs(z_hand) / sqrt(2)))
    res = stats.ranksum_pairs({"2m": [1, 2, 3], "4m": [4, 5, 6]})
    assert res["2m|4m"]["z"] == pytest.approx(-z_hand)
    assert res["2m|4m"]["significant"] is True


def test_ranksum_needs_two_per_group():
    with pytest.raises(SynergistError, match="at least 2"):
        stats.ranksum([1.0], [2.0, 3.0])
