"""Joint-angle targets of the thesis arm from real recordings (bpy-free).

:func:`load` reads ``--targets FILE``: an ``angles.csv`` (``synergist angles``: ``time_s`` and
``<dof>_deg`` columns) or a C3D whose ISB joint angles are computed on the fly
(``analysis.angles``), and maps the anatomical angles onto the arm's three hinges
(``analysis.angles.thesis_targets``: which anatomical angle feeds each hinge is stated in
:attr:`ArmTargets.convention`). Angles are degrees in files, radians here.

:func:`on_samples` puts the targets on the drive's sample times (linear interpolation, s);
targets that do not span the drive's times are a one-line error naming both spans. Frames,
where a user gives them, are 1-based (frame 1 is the first sample).
"""

from dataclasses import dataclass, field
import numpy as np

from ...errors import SynergistError
from .description import DOFS


@dataclass
class ArmTargets:
    """Target hinge angles q_rad (T x 3: shoulder, elbow, wrist; rad) at times t_s (T,) s."""

    t_s: np.ndarray
    q_rad: np.ndarray
    source: str
    convention: dict = field(default_factory=dict)   # dof -> which anatomical angle, how
    side: str = None
    notes: list = field(default_factory=list)

    @property
    def rate_hz(self):
        return float((len(self.t_s) - 1) / (self.t_s[-1] - self.t_s[0])) if len(self.t_s) > 1 else None

    def report(self):
        return {"source": self.source, "side": self.side, "convention": self.convention,
                "span_s": [float(self.t_s[0]), float(self.t_s[-1])], "n_samples": int(len(self.t_s)),
                "notes": self.notes}


def load(path, side="auto", markers=None, shoulder="elevation", desc=None):
    """:class:`ArmTargets` from an angles.csv or a C3D (angles computed on the fly):
    ``analysis.angles.load_targets`` then ``thesis_targets`` (``shoulder``: "elevation", the
    default, or "flexion" in the thorax's sagittal plane); ``desc`` an arm description whose
    joint ranges are checked (noted). Warnings (gaps interpolated, ranges) become notes."""
    import warnings

    from ...analysis import angles as A

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tg = A.load_targets(path, side=side, markers=markers)
        q, info = A.thesis_targets(tg, shoulder=shoulder, desc=desc)
    t = np.asarray(tg.time_s, dtype=float)
    q = np.asarray(q, dtype=float).T
    if q.shape != (len(t), len(DOFS)) or len(t) < 2:
        raise SynergistError(f"{path}: hinge targets of shape {q.shape} do not match {len(t)} times")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise SynergistError(f"{path}: target times must be finite and increasing")
    if not np.all(np.isfinite(q)):
        raise SynergistError(f"{path}: hinge targets hold NaN after gap filling")
    conventions = getattr(A, "CONVENTIONS", {})
    convention = {d: f"{info.get(d)}" + (f" ({conventions[info[d]]})" if info.get(d) in conventions else "")
                  for d in DOFS}
    convention["zero"] = "0 = arm hanging straight down; positive = the distal segment forward / up"
    notes = sorted({str(w.message) for w in caught})
    return ArmTargets(t, q, str(path), convention, tg.side, notes)


def on_samples(targets, times_s):
    """Targets (len(times_s) x 3, rad) at ``times_s`` (s) by linear interpolation; a time
    outside the targets' span (by more than half a sample) is a one-line error."""
    t = np.asarray(times_s, dtype=float)
    tt = targets.t_s
    half = 0.5 * float(np.median(np.diff(tt)))
    if t[0] < tt[0] - half or t[-1] > tt[-1] + half:
        raise SynergistError(f"{targets.source}: the targets span {tt[0]:g}-{tt[-1]:g} s, the drive "
                             f"{t[0]:g}-{t[-1]:g} s: choose a window inside both with --window START:STOP")
    return np.column_stack([np.interp(t, tt, targets.q_rad[:, j]) for j in range(3)])


def parse_window(text):
    """``"START:STOP"`` (s; either side may be empty) -> (start or None, stop or None)."""
    if not text:
        return None, None
    a, sep, b = str(text).partition(":")
    try:
        if not sep:
            raise ValueError
        lo = float(a) if a.strip() else None
        hi = float(b) if b.strip() else None
    except ValueError:
        raise SynergistError(f"--window {text!r}: expected START:STOP in seconds (e.g. 0.5:4.2)") from None
    if lo is not None and hi is not None and hi <= lo:
        raise SynergistError(f"--window {text!r}: STOP must be after START")
    return lo, hi


def frames_to_index(frames, n_samples, what="--target-frames"):
    """1-based frames (1..n_samples) -> 0-based sample indices; out of range: one-line error."""
    f = np.asarray(frames)
    if f.size == 0 or not np.all(np.isfinite(f.astype(float))) or np.any(f != np.round(f)):
        raise SynergistError(f"{what}: frames must be whole numbers (1-based)")
    f = f.astype(int)
    bad = f[(f < 1) | (f > n_samples)]
    if bad.size:
        raise SynergistError(f"{what}: frame {int(bad[0])} is outside 1-{n_samples} (frames are 1-based)")
    return f - 1
