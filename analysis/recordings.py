"""Recordings: C3D and CSV loading, channel selection by label, trials (bpy-free).

- :func:`load_c3d`: markers (m) and analog channels with their own rates (Hz), labels, units,
  descriptions, first frame, force-plate channels and events, through the ``c3d`` package,
  every size checked against the file first (:mod:`.c3d_reader`).
- :func:`load_csv`: a ``time`` column in seconds and one column per channel, bounded
  (:mod:`.csv_reader`).
- :func:`select`: pick channels by label list or regular expression, or by default the
  channels that look like EMG (:mod:`.emg_channels`), and map them to muscle names
  (:mod:`.channels`), never by position; all-zero channels are dropped with a warning.
- :func:`make_trial`: one trial (condition label, optional subject id, optional window given in
  seconds or by event labels) as a muscles x samples array at the analog rate.
"""

import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import SynergistError
from . import channels as _channels
from . import emg_channels, marker_labels


class RecordingWarning(UserWarning):
    """A channel or trial was excluded or changed (message names it)."""


@dataclass
class Recording:
    """One file. Analog data is channels x samples; points frames x markers x 3 in metres
    (NaN = gap; ``point_units`` is "m", or the file's unit when it is not mm / cm / m).

    ``t0_s`` is the time of the first frame / sample (first_frame - 1) / point_rate (0 for a
    first frame of 0); event times are in the same clock (0 s = frame 1). Marker labels are
    kept as the file has them (with a subject prefix such as ``Skeleton_001_``);
    :attr:`marker_names` and :meth:`marker` match them without it.
    """

    path: str
    analog: np.ndarray
    analog_rate: float
    analog_labels: list
    analog_units: list = field(default_factory=list)
    points: np.ndarray = None
    point_rate: float = None
    point_labels: list = field(default_factory=list)
    point_units: str = ""
    first_frame: int = 1
    t0_s: float = 0.0
    events: list = field(default_factory=list)  # (label, time_s)
    analog_descriptions: list = field(default_factory=list)
    point_units_file: str = ""  # POINT:UNITS as the file has it (cleaned)
    force_plate_labels: list = field(default_factory=list)  # analog channels of force plates

    @property
    def marker_names(self):
        """Marker labels without their subject prefix (``Skeleton_001_C7`` -> ``C7``)."""
        return marker_labels.bare_labels(self.point_labels)

    def marker_index(self, name):
        """Index of a marker by label, with or without its subject prefix; None if absent or
        ambiguous."""
        return marker_labels.find(self.point_labels, name)

    def marker(self, name):
        """The frames x 3 track (m) of one marker, matched as :meth:`marker_index`."""
        i = self.marker_index(name)
        if i is None:
            bare = [lab for lab in self.marker_names if lab.lower() == str(name).strip().lower()]
            what = "several markers are" if len(bare) > 1 else "no marker is"
            raise SynergistError(f"{self.path}: {what} named {name!r} (markers: "
                                 f"{', '.join(self.point_labels)[:200]})")
        return self.points[:, i]

    @property
    def name(self):
        return Path(self.path).stem

    @property
    def duration_s(self):
        return self.analog.shape[1] / self.analog_rate if self.analog.size else 0.0


@dataclass
class Trial:
    """A selected trial: data is muscles x samples at ``rate`` Hz, starting at ``t0_s``."""

    name: str
    condition: str
    muscles: list
    data: np.ndarray
    rate: float
    subject: str = None
    labels: list = None  # source channel label per muscle
    t0_s: float = 0.0
    source: str = None
    window_s: tuple = None
    excluded: list = field(default_factory=list)  # [(label, reason)]


# ----------------------------------------------------------------------------- loading
def load(path, progress=None, **kw):
    """Load a .c3d or .csv file by its extension (``progress`` as for :func:`load_c3d`)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".c3d":
        return load_c3d(path, progress=progress)
    if suffix in (".csv", ".txt", ".tsv"):
        return load_csv(path, progress=progress, **kw)
    raise SynergistError(f"{path}: unknown recording type {suffix!r} (expected .c3d or .csv)")


def load_c3d(path, progress=None):
    """Read a C3D file into a :class:`Recording` (markers in m), checked and bounded by
    :mod:`.c3d_reader`. ``progress(fraction)`` may raise ``errors.Cancelled``."""
    from . import c3d_reader

    return Recording(**c3d_reader.read(path, progress=progress))


def load_csv(path, time_column="time", progress=None):
    """Read a CSV with a ``time`` column (s) and one column per channel (:mod:`.csv_reader`).

    The sampling rate is 1 / median step (1 Hz..100 kHz); the time must increase with steps
    equal within 1 %.
    """
    from . import csv_reader

    return Recording(**csv_reader.read(path, time_column=time_column, progress=progress))


# ----------------------------------------------------------------------------- selection
def select(rec, channels=None, muscles=None):
    """Choose analog channels of ``rec`` and name them; returns (labels, names, data, excluded).

    ``channels``: None (the default choice, :func:`emg_channels.default_choice`: the channels
    that look like EMG by label, description and unit; a one-line error listing the labels when
    none does; EMG-looking channels left out are named in a warning), a list of labels (exact,
    after trimming), or a regular expression (a str, matched with re.search against each label).
    ``muscles``: the muscle names wanted, in the output order; each must be found among the
    channels by :func:`channels.match`. All-zero channels are excluded with one
    :class:`RecordingWarning` naming them (listed in ``excluded``).
    """
    labels = list(rec.analog_labels)
    if not labels:
        raise SynergistError(f"{rec.path}: no analog channels")
    if channels is None and muscles is not None:
        picked = list(range(len(labels)))
    elif channels is None:
        choice = emg_channels.default_choice(rec)
        chosen = set(choice.labels)
        picked = [i for i, lab in enumerate(labels) if lab in chosen]
        msg = emg_channels.left_out_message(rec, choice.left_out)
        if msg:
            warnings.warn(msg, RecordingWarning, stacklevel=2)
    elif isinstance(channels, str):
        try:
            pattern = re.compile(channels)
        except re.error as exc:
            raise SynergistError(f"channel pattern {channels!r}: invalid regular expression ({exc})") from None
        picked = [i for i, lab in enumerate(labels) if pattern.search(lab)]
        if not picked:
            raise SynergistError(f"{rec.path}: no channel label matches {channels!r} "
                                 f"(channels: {', '.join(labels)[:200]})")
    else:
        index = {lab.strip(): i for i, lab in enumerate(labels)}
        picked = []
        for want in channels:
            key = str(want).strip()
            if key not in index:
                raise SynergistError(f"{rec.path}: no channel {key!r} "
                                     f"(channels: {', '.join(labels)[:200]})")
            picked.append(index[key])
    if muscles is not None:
        try:
            found = _channels.match([labels[i] for i in picked], muscles)
        except ValueError as exc:
            raise SynergistError(f"{rec.path}: {exc}") from None
        missing = [m for m in muscles if m not in found]
        if missing:
            raise SynergistError(f"{rec.path}: no channel for muscle {missing[0]}"
                                 + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""))
        lab_to_i = {labels[i]: i for i in picked}
        picked = [lab_to_i[found[m]] for m in muscles]
        names = list(muscles)
    else:
        names = [_channels.name_for(labels[i]) for i in picked]
        # Two channels with the same cleaned name keep their full labels instead.
        clash = {nm for nm in names if names.count(nm) > 1}
        names = [labels[i].strip() if nm in clash else nm for i, nm in zip(picked, names)]
        if len(set(names)) < len(names):
            dup = next(nm for nm in names if names.count(nm) > 1)
            raise SynergistError(f"{rec.path}: two selected channels are both labelled {dup!r}")
    data = rec.analog[picked]
    excluded = []
    keep = []
    for k, i in enumerate(picked):
        x = data[k]
        if not np.isfinite(x).all():
            raise SynergistError(f"{rec.path}: channel {labels[i]!r} has non-finite samples")
        if not np.any(x != 0):
            excluded.append((labels[i], "all zero"))
        else:
            keep.append(k)
    if not keep:
        raise SynergistError(f"{rec.path}: every selected channel is all zero "
                             f"({emg_channels.listing([lab for lab, _ in excluded], 200)})")
    if excluded:
        zero = [lab for lab, _ in excluded]
        warnings.warn(f"{rec.path}: {len(zero)} channel(s) all zero, excluded: {emg_channels.listing(zero)}",
                      RecordingWarning, stacklevel=2)
    return ([labels[picked[k]] for k in keep], [names[k] for k in keep], data[keep], excluded)


def _event_time(rec, label):
    hits = [t for lab, t in rec.events if lab.lower() == str(label).lower()
            or lab.lower().endswith(" " + str(label).lower())]
    if not hits:
        names = ", ".join(sorted({lab for lab, _ in rec.events})) or "none"
        raise SynergistError(f"{rec.path}: no event {label!r} (events: {names})")
    return hits[0]


def make_trial(rec, condition, *, channels=None, muscles=None, subject=None, name=None,
               window=None, events=None):
    """A :class:`Trial` from a recording.

    ``window``: (start_s, stop_s) in the recording's clock (t0_s is the first sample);
    ``events``: (start_label, stop_label) of events in the file. At most one of them.
    """
    labels, names, data, excluded = select(rec, channels, muscles)
    t0 = rec.t0_s
    win = None
    if window is not None and events is not None:
        raise SynergistError(f"{rec.path}: give a window in seconds or by events, not both")
    if events is not None:
        window = (_event_time(rec, events[0]), _event_time(rec, events[1]))
    if window is not None:
        start, stop = float(window[0]), float(window[1])
        end = t0 + data.shape[1] / rec.analog_rate
        if not (np.isfinite(start) and np.isfinite(stop)) or stop <= start:
            raise SynergistError(f"{rec.path}: empty window {start:g}..{stop:g} s")
        if start < t0 - 1e-9 or stop > end + 1e-9:
            raise SynergistError(f"{rec.path}: window {start:g}..{stop:g} s outside the "
                                 f"recording ({t0:g}..{end:g} s)")
        i0 = int(round((start - t0) * rec.analog_rate))
        i1 = int(round((stop - t0) * rec.analog_rate))
        data = data[:, i0:i1]
        t0 = t0 + i0 / rec.analog_rate
        win = (start, stop)
    return Trial(name=name or rec.name, condition=str(condition), muscles=names, data=data,
                 rate=float(rec.analog_rate), subject=subject, labels=labels, t0_s=t0,
                 source=rec.path, window_s=win, excluded=excluded)
