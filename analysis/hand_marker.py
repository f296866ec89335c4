"""The recorded hand marker of a throw: position (m), speed (m/s), release (bpy-free).

- Side, marker set and release come from :func:`analysis.angles.joint_angles.from_recording`
  (side ``auto``: the arm whose hand marker is faster; release ``events["release_s"]``: the
  peak speed of the set's hand marker), so they are the ones the joint-angle targets use.
- Marker rule: the set's ``HAND`` marker (``FIN`` on Plug-in Gait, at the 2nd metacarpal's
  head: MyoArm's hand point, the ``2proxph_r`` body) when it has no gap longer than ``max_gap_s``; else
  the midpoint of the wrist markers ``RS``/``US`` (``WRA``/``WRB``) when they have none; else
  ``FIN`` with NaN in its long gaps. :attr:`RecordedHand.markers` and ``rule`` say which.
- Filter: once, the joint angles' own 2nd-order zero-phase Butterworth
  (:func:`analysis.angles.markers.prepare`, default 20 Hz, the OBP value).
- Speed: the norm of the derivative of a cubic spline (:class:`scipy.interpolate.CubicSpline`,
  not-a-knot) through the filtered positions; with ``rate_hz`` the spline is sampled on
  ``k / rate_hz`` s (k = 0 .. floor(duration x rate_hz)), the grid of the MyoArm targets.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from ..errors import SynergistError
from .angles.markers import DEFAULT_CUTOFF_HZ, DEFAULT_MAX_GAP_S, prepare


@dataclass
class RecordedHand:
    """The hand marker of one throw on ``t`` (s from the first frame, at ``rate_hz``)."""

    t: np.ndarray              # (T,) s
    position: np.ndarray       # (T x 3) m, lab axes, NaN in long gaps
    speed: np.ndarray          # (T,) m/s
    rate_hz: float             # rate of t (the file's, or the one asked for)
    side: str                  # R or L
    markers: tuple             # the label(s) used: (FIN,) or (WRA, WRB) (midpoint)
    rule: str                  # one line: which marker and why
    cutoff_hz: float           # low-pass cut-off used (None: none)
    release_s: float           # s from the first frame (peak speed of the set's HAND marker)
    release_frame: int         # frame of release on t
    release_speed_m_s: float   # speed at release_s (the spline, exactly at that time)
    peak_speed_m_s: float      # highest speed over the file's frames
    peak_s: float              # its time, s from the first frame
    source: str = ""
    notes: list = field(default_factory=list)

    def summary(self):
        """JSON-ready scalars (no arrays)."""
        return {"side": self.side, "markers": list(self.markers), "rule": self.rule, "cutoff_hz": self.cutoff_hz,
                "rate_hz": self.rate_hz, "release_s": self.release_s, "release_frame": self.release_frame,
                "release_speed_m_s": self.release_speed_m_s, "peak_speed_m_s": self.peak_speed_m_s,
                "peak_s": self.peak_s, "source": self.source}


def _recording(path_or_c3d):
    if hasattr(path_or_c3d, "points") and hasattr(path_or_c3d, "point_labels"):
        return path_or_c3d
    from . import recordings

    path = Path(path_or_c3d)
    if path.suffix.lower() != ".c3d":
        raise SynergistError(f"{path}: the recorded hand marker is read from a C3D with markers")
    return recordings.load_c3d(str(path))


def _complete(p):
    return bool(np.all(np.isfinite(p)))


def recorded_hand(path_or_c3d, side="auto", cutoff_hz=DEFAULT_CUTOFF_HZ, rate_hz=None, max_gap_s=DEFAULT_MAX_GAP_S):
    """The recorded hand marker of a C3D (a path, or an ``analysis.recordings.Recording``):
    :class:`RecordedHand` on the file's frames, or resampled at ``rate_hz`` (Hz; e.g. the
    simulation's 200 Hz). ``side`` auto, R or L; ``cutoff_hz`` the low-pass (None: none)."""
    from .angles import joint_angles

    rec = _recording(path_or_c3d)
    where = str(rec.path)
    if rate_hz is not None and not (np.isfinite(rate_hz) and rate_hz > 0):
        raise SynergistError(f"{where}: hand marker resampling rate must be > 0 Hz, got {rate_hz!r}")
    ja = joint_angles.from_recording(rec, side=side, cutoff_hz=cutoff_hz, max_gap_s=max_gap_s)
    arm = ja.marker_map[ja.side]
    hand, wrists = arm["HAND"], (arm["RS"], arm["US"])
    prep = prepare(rec.points, rec.point_labels, rec.point_rate, units=rec.point_units or "mm",
                   wanted=[hand, *wrists], cutoff_hz=cutoff_hz, max_gap_s=max_gap_s, where=where)
    P = prep.points
    if _complete(P[hand]):
        p, markers, rule = P[hand], (hand,), f"{hand}: the marker set's hand marker, no long gap"
    elif _complete(P[wrists[0]]) and _complete(P[wrists[1]]):
        p, markers = 0.5 * (P[wrists[0]] + P[wrists[1]]), wrists
        rule = f"midpoint of {wrists[0]} and {wrists[1]}: {hand} has a gap longer than {max_gap_s:g} s"
    else:
        p, markers = P[hand], (hand,)
        rule = f"{hand} with NaN in its long gaps (the wrist markers {', '.join(wrists)} have long gaps too)"
    rate = float(prep.rate_hz)
    t_in = np.arange(len(p)) / rate
    ok = np.all(np.isfinite(p), axis=1)
    if ok.sum() < 4:
        raise SynergistError(f"{where}: hand marker {markers[0]} has fewer than 4 frames with a position")
    spline = CubicSpline(t_in[ok], p[ok], axis=0)
    speed_in = np.linalg.norm(spline(t_in, 1), axis=1)
    speed_in[~ok] = np.nan
    if "release_s" not in ja.events:
        raise SynergistError(f"{where}: no release found (hand marker {hand} has no speed peak)")
    release_s = float(ja.events["release_s"]) - float(ja.time_s[0])
    k_peak = int(np.nanargmax(speed_in))
    if rate_hz is None:
        t, pos, speed, out_rate = t_in, p, speed_in, rate
    else:
        out_rate = float(rate_hz)
        t = np.arange(int(np.floor(t_in[-1] * out_rate + 1e-9)) + 1) / out_rate
        pos = spline(t)
        speed = np.linalg.norm(spline(t, 1), axis=1)
        gap = ~ok[np.clip(np.rint(t * rate).astype(int), 0, len(ok) - 1)]
        pos[gap] = np.nan
        speed[gap] = np.nan
    release_frame = int(min(round(release_s * out_rate), len(t) - 1))
    return RecordedHand(t=t, position=pos, speed=speed, rate_hz=out_rate, side=ja.side, markers=tuple(markers),
                        rule=rule, cutoff_hz=prep.cutoff_hz, release_s=release_s, release_frame=release_frame,
                        release_speed_m_s=float(np.linalg.norm(spline(release_s, 1))),
                        peak_speed_m_s=float(speed_in[k_peak]), peak_s=float(t_in[k_peak]), source=where,
                        notes=[f"release: {ja.event_notes.get('release_s', '')}"])
