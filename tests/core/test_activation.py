"""The Eq 4.10-4.13 activation filter: exact ZOH coefficients, unit gain, step response."""

import numpy as np
import pytest
from scipy import signal

from synergist.errors import SynergistError
from synergist.sim import activation


def _zoh(tau_act, tau_ne, dt):
    """scipy's ZOH discretisation of 1 / ((1 + tau_act p)(1 + tau_ne p)), normalised to z^2."""
    den = np.polymul([tau_act, 1.0], [tau_ne, 1.0])
    num, dden, _ = signal.cont2discrete(([1.0], den), dt, method="zoh")
    num = np.ravel(num) / dden[0]
    dden = np.asarray(dden) / dden[0]
    return num, dden


@pytest.mark.parametrize("tau_act,tau_ne,dt", [(0.05, 0.001, 0.01), (0.04, 0.01, 0.001),
                                               (0.05, 0.05, 0.01)])
def test_coefficients_match_cont2discrete(tau_act, tau_ne, dt):
    k = activation.filter_coefficients(tau_act, tau_ne, dt)
    num, den = _zoh(tau_act, tau_ne, dt)
    assert abs(num[0]) < 1e-9  # strictly proper: no z^2 term in the numerator
    np.testing.assert_allclose([k.sigma1, k.sigma0], num[1:], atol=1e-9, rtol=0)
    np.testing.assert_allclose([k.kappa2, k.kappa1, k.kappa0], den, atol=1e-9, rtol=0)
    assert abs(k.gain - 1.0) < 1e-9


def test_printed_sigma0_is_the_typo():
    k = activation.filter_coefficients()
    wrong = activation.printed_sigma0()
    gain = (k.sigma1 + wrong) / (k.kappa2 + k.kappa1 + k.kappa0)
    assert abs(wrong - k.sigma0) > 1.0
    assert 80 < abs(gain) < 110  # METHOD.md: "about 93 instead of 1"


def test_step_settles_to_one_and_matches_recursion():
    k = activation.filter_coefficients()
    x = np.ones(200)  # 2 s at 100 Hz (e^(-40) left of the step)
    y = activation.apply_filter(x, k)
    assert y[0] == 0.0  # Eq 4.12: the output lags the input by one sample
    assert abs(y[-1] - 1.0) < 1e-9
    assert np.all(np.diff(y) >= -1e-12) and y.max() <= 1 + 1e-9  # overdamped: no overshoot
    # 63 % of the step after about tau_act + tau_ne (between 5 and 7 samples at 10 ms)
    assert 4 <= int(np.argmax(y >= 1 - np.exp(-1))) <= 7
    # the Eq 4.12 recursion written out by hand, divided by the gain (Eq 4.13)
    ref = np.zeros_like(x)
    raw = np.zeros_like(x)
    for n in range(len(x)):
        raw[n] = (-k.kappa1 * (raw[n - 1] if n >= 1 else 0) - k.kappa0 * (raw[n - 2] if n >= 2 else 0)
                  + k.sigma1 * (x[n - 1] if n >= 1 else 0) + k.sigma0 * (x[n - 2] if n >= 2 else 0))
        ref[n] = raw[n] / k.gain
    np.testing.assert_allclose(y, ref, atol=1e-12)


def test_filter_along_time_axis_and_steady_start():
    rng = np.random.default_rng(0)
    C = rng.uniform(0, 1, size=(3, 50))
    y = activation.apply_filter(C)  # N x T, time last
    np.testing.assert_allclose(y[1], activation.apply_filter(C[1]))
    const = np.full((2, 30), 0.4)
    np.testing.assert_allclose(activation.apply_filter(const, initial="steady"), const, atol=1e-12)
    # smoothing: the filtered noise varies less from sample to sample
    assert np.abs(np.diff(y, axis=1)).mean() < 0.5 * np.abs(np.diff(C, axis=1)).mean()


def test_bad_input():
    with pytest.raises(SynergistError, match="tau_act"):
        activation.filter_coefficients(tau_act=-1.0)
    with pytest.raises(SynergistError, match="NaN"):
        activation.apply_filter(np.array([0.1, np.nan]))
    with pytest.raises(SynergistError, match="initial"):
        activation.apply_filter(np.ones(4), initial="warm")
