"""Marker trajectories made ready for joint angles: units, gaps, low-pass filter (bpy-free).

- Units: ``mm``, ``cm`` and ``m`` (NUL- or space-padded, as real exporters write them) -> m.
- Gaps (NaN frames): runs up to ``max_gap_s`` (default 0.1 s) are bridged by a cubic spline
  through the valid samples (:class:`scipy.interpolate.CubicSpline`); longer runs are bridged
  for filtering only and then set back to NaN, and reported.
- Low-pass: Butterworth, 2nd order run forwards and backwards (zero phase, 4th order overall,
  the way Visual3D and the OpenBiomechanics pipeline state it), cut-off ``cutoff_hz`` (default
  20 Hz, the OBP value), capped at 0.4 x the marker rate with a warning.
"""

import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.signal import butter, sosfiltfilt

from ...errors import SynergistError

UNIT_SCALE = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "dm": 0.1}
DEFAULT_CUTOFF_HZ = 20.0
DEFAULT_MAX_GAP_S = 0.1


class AngleWarning(UserWarning):
    """Something about the markers or angles a user should know (message names it)."""


@dataclass
class Gap:
    marker: str
    start_s: float
    stop_s: float
    filled: bool


@dataclass
class Prepared:
    """Marker trajectories in m, filtered: ``points[label]`` is T x 3 (NaN in long gaps)."""

    points: dict
    rate_hz: float
    cutoff_hz: float
    gaps: list = field(default_factory=list)


def unit_scale(units, where="markers"):
    """Factor from the file's point unit to m (``m\\x00\\x00\\x00`` reads as ``m``)."""
    u = str(units or "").replace("\x00", "").strip().lower()
    if u in UNIT_SCALE:
        return UNIT_SCALE[u]
    raise SynergistError(f"{where}: unknown marker unit {u!r} (expected mm, cm or m)")


def _runs(bad):
    """(start, stop) index runs where ``bad`` is True (stop exclusive)."""
    d = np.diff(np.concatenate([[0], bad.astype(int), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def fill(x, rate_hz, max_gap_s, label="marker"):
    """Bridge the NaN frames of one T x 3 trajectory; returns (filled, long-gap mask, gaps)."""
    x = np.array(x, dtype=float)
    bad = ~np.all(np.isfinite(x), axis=1)
    T = len(x)
    if (~bad).sum() < 4:
        raise SynergistError(f"marker {label}: fewer than 4 frames with a position ({T} frames)")
    long_mask = np.zeros(T, bool)
    gaps = []
    if not bad.any():
        return x, long_mask, gaps
    t = np.arange(T)
    ok = ~bad
    spline = CubicSpline(t[ok], x[ok], axis=0)
    first, last = int(np.argmax(ok)), int(T - 1 - np.argmax(ok[::-1]))
    for a, b in _runs(bad):
        length_s = (b - a) / rate_hz
        edge = a == 0 or b == T
        if edge:  # hold the nearest valid sample (no extrapolation)
            x[a:b] = x[first] if a == 0 else x[last]
        else:
            x[a:b] = spline(t[a:b])
        filled = length_s <= max_gap_s
        if not filled:
            long_mask[a:b] = True
        gaps.append(Gap(label, a / rate_hz, b / rate_hz, filled))
    return x, long_mask, gaps


def lowpass(x, rate_hz, cutoff_hz):
    """Zero-phase Butterworth low-pass of a T x k array (2nd order, forwards and backwards)."""
    sos = butter(2, cutoff_hz, btype="low", fs=rate_hz, output="sos")
    padlen = min(3 * 2 * sos.shape[0], len(x) - 1)
    return sosfiltfilt(sos, x, axis=0, padlen=padlen)


def prepare(points, labels, rate_hz, units="m", wanted=None, cutoff_hz=DEFAULT_CUTOFF_HZ,
            max_gap_s=DEFAULT_MAX_GAP_S, where="markers"):
    """Scale to m, fill gaps and filter the markers named in ``wanted`` (default: all).

    ``points``: T x M x 3 in ``units``; returns :class:`Prepared`. ``cutoff_hz=None`` skips the
    filter. Long gaps give an :class:`AngleWarning` each.
    """
    if not (isinstance(rate_hz, (int, float)) and np.isfinite(rate_hz) and rate_hz > 0):
        raise SynergistError(f"{where}: invalid marker rate {rate_hz!r} Hz")
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 3 or pts.shape[2] != 3 or pts.shape[1] != len(labels):
        raise SynergistError(f"{where}: expected T x {len(labels)} x 3 marker positions, got {pts.shape}")
    if pts.shape[0] < 10:
        raise SynergistError(f"{where}: only {pts.shape[0]} frames (at least 10 are needed)")
    scale = unit_scale(units, where)
    cut = None
    if cutoff_hz is not None:
        if not (np.isfinite(cutoff_hz) and cutoff_hz > 0):
            raise SynergistError(f"{where}: low-pass cut-off must be > 0 Hz, got {cutoff_hz!r}")
        cut = float(cutoff_hz)
        if cut > 0.4 * rate_hz:
            warnings.warn(f"{where}: low-pass cut-off {cut:g} Hz lowered to {0.4 * rate_hz:g} Hz "
                          f"(0.4 x the {rate_hz:g} Hz marker rate)", AngleWarning, stacklevel=2)
            cut = 0.4 * rate_hz
    index = {lab: i for i, lab in enumerate(labels)}
    out, gaps = {}, []
    for lab in (wanted if wanted is not None else labels):
        x = pts[:, index[lab], :] * scale
        x, long_mask, g = fill(x, float(rate_hz), max_gap_s, label=lab)
        gaps += g
        if cut is not None:
            x = lowpass(x, float(rate_hz), cut)
        x[long_mask] = np.nan
        out[lab] = x
    for g in gaps:
        if not g.filled:
            warnings.warn(f"{where}: marker {g.marker} missing {g.start_s:.3f}-{g.stop_s:.3f} s "
                          f"(longer than {max_gap_s:g} s): angles there are NaN", AngleWarning, stacklevel=2)
    return Prepared(points=out, rate_hz=float(rate_hz), cutoff_hz=cut, gaps=gaps)
