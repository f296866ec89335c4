"""Recordings: C3D and CSV loading, channel selection by label, trials (bpy-free).

- :func:`load_c3d`: markers and analog channels with their own rates (Hz), labels, units, first
  frame and events (header events and the EVENT group), through the ``c3d`` package.
- :func:`load_csv`: a ``time`` column in seconds and one column per channel.
- :func:`select`: pick channels by label list or regular expression and map them to muscle
  names (:mod:`.channels`), never by position; all-zero channels are dropped with a warning.
- :func:`make_trial`: one trial (condition label, optional subject id, optional window given in
  seconds or by event labels) as a muscles x samples array at the analog rate.
"""

import csv
import io
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import SynergistError
from . import channels as _channels


class RecordingWarning(UserWarning):
    """A channel or trial was excluded or changed (message names it)."""


@dataclass
class Recording:
    """One file. Analog data is channels x samples; points frames x markers x 3 (NaN = gap).

    ``t0_s`` is the time of the first frame / sample (first_frame - 1) / point_rate; event times
    are in the same clock (0 s = frame 1).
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
def load(path, **kw):
    """Load a .c3d or .csv file by its extension."""
    suffix = Path(path).suffix.lower()
    if suffix == ".c3d":
        return load_c3d(path)
    if suffix in (".csv", ".txt", ".tsv"):
        return load_csv(path, **kw)
    raise SynergistError(f"{path}: unknown recording type {suffix!r} (expected .c3d or .csv)")


def _strings(param):
    if param is None:
        return []
    try:
        return [s.strip() for s in param.string_array]
    except Exception:  # noqa: BLE001 - malformed string parameter: treat as absent
        return []


def load_c3d(path):
    """Read a C3D file into a :class:`Recording` (markers in the file's units, e.g. mm)."""
    import c3d

    path = str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise SynergistError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if len(raw) < 512:
        raise SynergistError(f"{path}: not a C3D file ({len(raw)} bytes, a header alone is 512)")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            reader = c3d.Reader(io.BytesIO(raw))
            frames = list(reader.read_frames(copy=True))
    except SynergistError:
        raise
    except Exception as exc:  # noqa: BLE001 - the c3d package raises many kinds on bad files
        raise SynergistError(f"{path}: corrupt C3D file ({type(exc).__name__}: "
                             f"{' '.join(str(exc).split())[:120]})") from None
    truncated = [w for w in caught if "end of file" in str(w.message).lower()]
    try:
        n_frames_expected = int(reader.frame_count)
        point_rate = float(reader.point_rate)
        analog_rate = float(reader.analog_rate) if reader.analog_used else 0.0
        first_frame = int(reader.first_frame)
    except Exception as exc:  # noqa: BLE001
        raise SynergistError(f"{path}: corrupt C3D parameters ({type(exc).__name__})") from None
    if truncated or len(frames) < n_frames_expected:
        raise SynergistError(f"{path}: truncated C3D file: {len(frames)} of {n_frames_expected} "
                             "frames could be read")
    if not frames:
        raise SynergistError(f"{path}: the C3D file holds no frames")
    if not point_rate > 0:
        raise SynergistError(f"{path}: invalid point rate {point_rate} Hz")
    pts = np.stack([f[1] for f in frames]).astype(np.float64)
    points = pts[:, :, :3].copy()
    points[pts[:, :, 3] < 0] = np.nan  # residual -1 marks an invalid sample
    n_analog = int(reader.analog_used)
    if n_analog:
        analog = np.concatenate([f[2] for f in frames], axis=1).astype(np.float64)
    else:
        analog = np.zeros((0, 0))
    a_labels = _strings(reader.get("ANALOG:LABELS"))[:n_analog]
    a_labels += [f"analog{i + 1}" for i in range(len(a_labels), n_analog)]
    a_units = _strings(reader.get("ANALOG:UNITS"))[:n_analog]
    p_labels = _strings(reader.get("POINT:LABELS"))[: points.shape[1]]
    p_labels += [f"point{i + 1}" for i in range(len(p_labels), points.shape[1])]
    pu = reader.get("POINT:UNITS")
    p_units = pu.string_value.strip() if pu is not None else ""
    return Recording(path=path, analog=analog, analog_rate=analog_rate, analog_labels=a_labels,
                     analog_units=a_units, points=points, point_rate=point_rate,
                     point_labels=p_labels, point_units=p_units, first_frame=first_frame,
                     t0_s=(first_frame - 1) / point_rate, events=_c3d_events(reader))


def _c3d_events(reader):
    """(label, time_s) from the header event block and the EVENT group, time 0 at frame 1."""
    events = []
    try:
        for t, label in reader.header.events:
            events.append((str(label).strip(), float(t)))
    except Exception:  # noqa: BLE001 - an unreadable event block is no events
        pass
    group = reader.get("EVENT")
    if group is not None:
        try:
            labels = _strings(group.get("LABELS"))
            contexts = _strings(group.get("CONTEXTS"))
            times = group.get("TIMES").float_array  # 2 x n: minutes, seconds
            times = np.asarray(times, dtype=float).reshape(-1, 2) if np.size(times) else np.zeros((0, 2))
            for i, label in enumerate(labels[: len(times)]):
                ctx = contexts[i] + " " if i < len(contexts) and contexts[i] else ""
                events.append(((ctx + label).strip(), float(times[i, 0] * 60 + times[i, 1])))
        except Exception:  # noqa: BLE001
            pass
    return events


def load_csv(path, time_column="time"):
    """Read a CSV with a ``time`` column (s) and one column per channel.

    The sampling rate is 1 / median step; the time must increase with steps equal within 1 %.
    """
    path = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise SynergistError(f"{path}: cannot read ({exc})") from None
    dialect = csv.excel_tab if path.lower().endswith(".tsv") else csv.excel
    rows = [r for r in csv.reader(io.StringIO(text), dialect) if any(c.strip() for c in r)]
    if len(rows) < 2:
        raise SynergistError(f"{path}: empty CSV (a header and at least one row are needed)")
    header = [h.strip() for h in rows[0]]
    lower = [h.lower() for h in header]
    if time_column.lower() not in lower:
        raise SynergistError(f"{path}: no {time_column!r} column (columns: {', '.join(header)[:200]})")
    it = lower.index(time_column.lower())
    width = len(header)
    values = np.empty((len(rows) - 1, width))
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != width:
            raise SynergistError(f"{path}: line {r} has {len(row)} fields, the header has {width}")
        try:
            values[r - 2] = [float(c) for c in row]
        except ValueError:
            bad = next(c for c in row if not _is_float(c))
            raise SynergistError(f"{path}: line {r}: {bad!r} is not a number") from None
    bad = ~np.isfinite(values)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise SynergistError(f"{path}: line {r + 2}, column {header[c]!r}: non-finite value {values[r, c]}")
    t = values[:, it]
    if len(t) < 2:
        raise SynergistError(f"{path}: only one sample")
    dt = np.diff(t)
    if (dt <= 0).any():
        r = int(np.argmax(dt <= 0))
        raise SynergistError(f"{path}: time is not increasing at line {r + 3} ({t[r]} -> {t[r + 1]} s)")
    step = float(np.median(dt))
    if np.max(np.abs(dt - step)) > 0.01 * step:
        r = int(np.argmax(np.abs(dt - step)))
        raise SynergistError(f"{path}: uneven time step at line {r + 3} ({dt[r]:.6g} s, median {step:.6g} s)")
    labels = [h for i, h in enumerate(header) if i != it]
    data = np.delete(values, it, axis=1).T.copy()
    return Recording(path=path, analog=data, analog_rate=1.0 / step, analog_labels=labels,
                     t0_s=float(t[0]))


def _is_float(s):
    try:
        float(s)
        return True
    except ValueError:
        return False


# ----------------------------------------------------------------------------- selection
def select(rec, channels=None, muscles=None):
    """Choose analog channels of ``rec`` and name them; returns (labels, names, data, excluded).

    ``channels``: None (every channel that names a known muscle, or every channel if none
    does), a list of labels (exact, after trimming), or a regular expression (a str, matched
    with re.search against each label). ``muscles``: the muscle names wanted, in the output
    order; each must be found among the selected channels by :func:`channels.match`.
    All-zero channels are excluded with a :class:`RecordingWarning` (listed in ``excluded``).
    """
    labels = list(rec.analog_labels)
    if not labels:
        raise SynergistError(f"{rec.path}: no analog channels")
    if channels is None:
        picked = [i for i, lab in enumerate(labels) if _channels.muscle_for(lab)] or list(range(len(labels)))
        if muscles is not None:
            picked = list(range(len(labels)))
    elif isinstance(channels, str):
        try:
            pattern = re.compile(channels)
        except re.error as exc:
            raise SynergistError(f"channel pattern {channels!r}: invalid regular expression ({exc})") from None
        picked = [i for i, lab in enumerate(labels) if pattern.search(lab)]
        if not picked:
            raise SynergistError(f"{rec.path}: no channel label matches {channels!r}")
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
            msg = f"{rec.path}: channel {labels[i]!r} is all zero: excluded"
            warnings.warn(msg, RecordingWarning, stacklevel=2)
            excluded.append((labels[i], "all zero"))
        else:
            keep.append(k)
    if not keep:
        raise SynergistError(f"{rec.path}: every selected channel is all zero")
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
