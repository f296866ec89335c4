"""The activation-dynamics filter applied to optimised coefficients (thesis Eq 4.10-4.13).

Continuous model (Eq 4.10), tau_act and tau_ne in s::

    c_new(p) / c(p) = 1 / ((1 + tau_act p) (1 + tau_ne p))

discretised exactly with a zero-order hold at the sampling period ``dt`` = T_e (s) into
Eq 4.11, ``(sigma1 z + sigma0) / (z^2 + kappa1 z + kappa0)``, i.e. the recursion of Eq 4.12::

    y[n] = -kappa1 y[n-1] - kappa0 y[n-2] + sigma1 x[n-1] + sigma0 x[n-2]

then divided by its static gain (Eq 4.13). With ea = exp(-dt/tau_act), en = exp(-dt/tau_ne):

    sigma1 = (tau_act (1 - ea) - tau_ne (1 - en)) / (tau_act - tau_ne)   (as printed)
    sigma0 = ea en + (tau_ne ea - tau_act en) / (tau_act - tau_ne)       (corrected)
    kappa1 = -(ea + en),  kappa0 = ea en

The printed sigma0 of Eq 4.11 lacks the tau factors of its second term (a typo: with it the
static gain is about 93); the corrected form above is the exact ZOH discretisation, equal to
``scipy.signal.cont2discrete(..., method="zoh")``, and its static gain is 1 (up to rounding).
"""

from collections import namedtuple

import numpy as np
from scipy import signal

from ..errors import SynergistError

TAU_ACT_S = 0.05   # activation time constant (s), thesis 4.4
TAU_NE_S = 0.001   # neural-excitation delay (s), thesis 4.4
T_E_S = 0.01       # sampling period of the coefficients (s): the 100 Hz mocap rate

FilterCoefficients = namedtuple(
    "FilterCoefficients", "sigma1 sigma0 kappa2 kappa1 kappa0 gain tau_act tau_ne dt")
FilterCoefficients.__doc__ = (
    "Eq 4.11 coefficients (dimensionless) of the ZOH-discretised Eq 4.10; gain is the static "
    "gain Lambda = (sigma1 + sigma0) / (kappa2 + kappa1 + kappa0) of Eq 4.13; tau_act, tau_ne, "
    "dt in s.")


def _check_positive(name, value):
    if not np.isfinite(value) or value <= 0:
        raise SynergistError(f"activation filter: {name} = {value!r} s must be a positive number")


def filter_coefficients(tau_act=TAU_ACT_S, tau_ne=TAU_NE_S, dt=T_E_S):
    """The Eq 4.11 coefficients for time constants ``tau_act``, ``tau_ne`` (s) at period ``dt`` (s).

    Returns a :data:`FilterCoefficients` namedtuple (sigma1, sigma0, kappa2 = 1, kappa1,
    kappa0, gain, ...). ``tau_act == tau_ne`` (a double pole) is accepted via its limit.
    """
    for name, value in (("tau_act", tau_act), ("tau_ne", tau_ne), ("dt", dt)):
        _check_positive(name, value)
    ea, en = np.exp(-dt / tau_act), np.exp(-dt / tau_ne)
    if abs(tau_act - tau_ne) > 1e-12 * max(tau_act, tau_ne):
        sigma1 = (tau_act * (1 - ea) - tau_ne * (1 - en)) / (tau_act - tau_ne)
        sigma0 = ea * en + (tau_ne * ea - tau_act * en) / (tau_act - tau_ne)
    else:  # double pole at -1/tau: the limit of the two expressions above
        x = dt / tau_act
        sigma1 = 1 - ea - x * ea
        sigma0 = ea * ea - ea + x * ea
    kappa2, kappa1, kappa0 = 1.0, -(ea + en), ea * en
    gain = (sigma1 + sigma0) / (kappa2 + kappa1 + kappa0)
    return FilterCoefficients(float(sigma1), float(sigma0), kappa2, float(kappa1),
                              float(kappa0), float(gain), float(tau_act), float(tau_ne), float(dt))


def printed_sigma0(tau_act=TAU_ACT_S, tau_ne=TAU_NE_S, dt=T_E_S):
    """sigma0 exactly as printed in Eq 4.11 (with the typo), for the record and its test."""
    ea, en = np.exp(-dt / tau_act), np.exp(-dt / tau_ne)
    return float(en * ea - (en - ea) / (tau_act - tau_ne))


def apply_filter(c, coeffs=None, axis=-1, initial="zero"):
    """Filter coefficient curves ``c`` (sampled at ``coeffs.dt``) with Eq 4.12 / Eq 4.13.

    ``c``: array, time along ``axis`` (e.g. C with shape N x T). ``initial``: "zero" (the
    thesis recursion started from rest: y = 0 and x = 0 before the first sample) or "steady"
    (the filter starts settled at each curve's first value, so a constant passes unchanged).
    Returns an array of the same shape, divided by the static gain.
    """
    coeffs = filter_coefficients() if coeffs is None else coeffs
    x = np.asarray(c, dtype=float)
    if x.ndim == 0 or x.shape[axis] == 0:
        raise SynergistError(f"activation filter: input of shape {x.shape} has no samples")
    if not np.all(np.isfinite(x)):
        raise SynergistError("activation filter: input coefficients contain NaN or inf")
    b = np.array([0.0, coeffs.sigma1, coeffs.sigma0]) / coeffs.gain
    a = np.array([coeffs.kappa2, coeffs.kappa1, coeffs.kappa0])
    if initial == "zero":
        return signal.lfilter(b, a, x, axis=axis)
    if initial == "steady":
        zi = signal.lfilter_zi(b, a)
        x0 = np.take(x, [0], axis=axis)
        shape = [1] * x.ndim
        shape[axis] = zi.size
        y, _ = signal.lfilter(b, a, x, axis=axis, zi=zi.reshape(shape) * x0)
        return y
    raise SynergistError(f"activation filter: initial = {initial!r} must be 'zero' or 'steady'")
