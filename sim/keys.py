"""Coefficient curves as a few keys: interpolation and key reduction (bpy-free).

Interpolation (the contract with the Blender side): through the keys (frame, value) the curve
is the monotone piecewise-cubic Hermite interpolant (PCHIP, Fritsch-Carlson slopes,
``scipy.interpolate.PchipInterpolator``), held constant before the first and after the last
key (Blender's constant extrapolation). PCHIP never overshoots the key values, so keys in
[0, 1] give a curve in [0, 1]; between two keys it is one cubic segment. A cubic Hermite
segment on [f_k, f_k+1] with end slopes m_k, m_k+1 is exactly the Bezier segment with handles
at one third of the frame gap: (f_k + h/3, v_k + m_k h/3) and (f_k+1 - h/3, v_k+1 - m_k+1 h/3),
h = f_k+1 - f_k. :func:`bezier_handles` returns those handles, so an F-curve whose keys have
FREE handles set to them evaluates to the same curve as :func:`curve_from_keys` (Blender's own
auto-clamped handles give a close but not identical curve).
"""

import numpy as np
from scipy.interpolate import PchipInterpolator

from ..errors import SynergistError


def key_grid(n_samples, step):
    """The one key grid: 0-based key frames every ``step`` samples from 0, and the last sample
    (``n_samples - 1``) always (int array, increasing)."""
    if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or step < 1:
        raise SynergistError(f"keys: key step {step!r} must be a positive whole number of frames")
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) or n_samples < 1:
        raise SynergistError(f"keys: {n_samples!r} samples (need a positive whole number)")
    kf = np.arange(0, int(n_samples), int(step))
    return kf if kf[-1] == n_samples - 1 else np.append(kf, int(n_samples) - 1)


def _check_keys(key_frames, key_values):
    f = np.asarray(key_frames, dtype=float)
    v = np.asarray(key_values, dtype=float)
    if f.ndim != 1 or f.size == 0:
        raise SynergistError(f"keys: key_frames must be a non-empty 1-D array, got shape {f.shape}")
    if v.shape[-1:] != f.shape:
        raise SynergistError(f"keys: key_values shape {v.shape} does not end with the "
                             f"{f.size} key frames")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(v))):
        raise SynergistError("keys: key frames or values contain NaN or inf")
    if np.any(np.diff(f) <= 0):
        bad = int(np.argmax(np.diff(f) <= 0))
        raise SynergistError(f"keys: key frames must increase strictly (frame {f[bad]:g} is "
                             f"followed by {f[bad + 1]:g})")
    return f, v


def curve_from_keys(key_frames, key_values, frames):
    """Evaluate the key curve(s) at ``frames``.

    ``key_frames`` (K,) strictly increasing (frames, i.e. sample indices at the curve's rate,
    fractional allowed); ``key_values`` (K,) or (N x K); ``frames`` (T,). Returns (T,) or
    (N x T): PCHIP between keys, constant outside them, one key gives a constant.
    """
    f, v = _check_keys(key_frames, key_values)
    x = np.asarray(frames, dtype=float)
    if f.size == 1:
        return np.broadcast_to(v[..., :1], v.shape[:-1] + x.shape).copy()
    y = PchipInterpolator(f, v, axis=-1, extrapolate=False)(np.clip(x, f[0], f[-1]))
    y = np.where(x <= f[0], v[..., :1], y)  # exactly the end keys' values outside the keys
    return np.where(x >= f[-1], v[..., -1:], y)


def key_slopes(key_frames, key_values):
    """PCHIP slopes (value per frame) at the keys, same shape as ``key_values``."""
    f, v = _check_keys(key_frames, key_values)
    if f.size == 1:
        return np.zeros_like(v)
    return PchipInterpolator(f, v, axis=-1).derivative()(f)


def bezier_handles(key_frames, key_values):
    """Bezier handles that make an F-curve reproduce :func:`curve_from_keys` exactly.

    Returns ``(left, right)``, each of shape key_values.shape + (2,) holding (frame, value).
    The first key's left and the last key's right handles are flat (constant extrapolation).
    """
    f, v = _check_keys(key_frames, key_values)
    m = key_slopes(f, v)
    h = np.diff(f)
    h_left = np.concatenate([[h[0] if h.size else 1.0], h]) / 3.0
    h_right = np.concatenate([h, [h[-1] if h.size else 1.0]]) / 3.0
    m_left, m_right = m.copy(), m.copy()
    m_left[..., 0] = 0.0
    m_right[..., -1] = 0.0
    fb = np.broadcast_to(f, v.shape)
    left = np.stack([fb - h_left, v - m_left * h_left], axis=-1)
    right = np.stack([fb + h_right, v + m_right * h_right], axis=-1)
    return left, right


def reduce_keys(t, values, tol, max_keys=None):
    """Indices of samples to keep as keys so that the key curve stays within ``tol`` of values.

    ``t`` (T,) sample times or frames (increasing); ``values`` (T,) or (N x T) (one shared key
    set for all N curves); ``tol`` the largest allowed absolute error (same unit as values).
    Greedy: start from the first and last samples, then repeatedly add the sample of largest
    error (over all curves) until every error is <= tol, or ``max_keys`` keys are used.
    Returns the sorted int array of kept sample indices.
    """
    t = np.asarray(t, dtype=float)
    y = np.atleast_2d(np.asarray(values, dtype=float))
    if t.ndim != 1 or t.size < 1 or y.shape[-1] != t.size or y.ndim != 2:
        raise SynergistError(f"reduce_keys: values shape {np.shape(values)} does not match "
                             f"{t.size} sample times")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise SynergistError("reduce_keys: times or values contain NaN or inf")
    if np.any(np.diff(t) <= 0):
        raise SynergistError("reduce_keys: sample times must increase strictly")
    if not np.isfinite(tol) or tol < 0:
        raise SynergistError(f"reduce_keys: tol = {tol!r} must be a non-negative number")
    limit = t.size if max_keys is None else max(1, int(max_keys))
    keep = sorted({0, t.size - 1})[:limit]
    while len(keep) < limit:
        idx = np.array(keep)
        err = np.abs(curve_from_keys(t[idx], y[:, idx], t) - y).max(axis=0)
        worst = int(np.argmax(err))
        if err[worst] <= tol:
            break
        keep = sorted(set(keep) | {worst})
    return np.array(keep, dtype=int)
