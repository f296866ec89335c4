"""Guarded C3D reading through the ``c3d`` package (bpy-free).

The ``c3d`` package parses the header and the parameter section; this module checks every size
before a frame is read and turns the package's complaints into one-line
:class:`~synergist.errors.SynergistError`\\ s, so no file can make time or memory grow beyond what
its bytes justify:

- the file is at most :data:`MAX_BYTES`; the header's parameter and data pointers must lie inside
  the file, and the data must start after the parameter section (never inside the header);
- the header's data start and POINT:DATA_START must agree (the package's "inconsistent data
  block" warning is an error here), as must the package's own consistency checks;
- marker and analog rates lie in :data:`RATE_HZ`; the analog rate is a whole multiple of the
  marker rate; a frame holds at least one byte;
- the frames read are at most what the bytes after the data start hold (frames x
  (points x 4 + analog channels x samples per frame) x bytes per word), whatever the header,
  POINT:FRAMES, POINT:LONG_FRAMES or TRIAL:ACTUAL_END_FIELD claim. When those counts disagree
  the file is read as what it holds, with a warning naming the numbers; when it holds fewer
  frames than the smallest of them, it is truncated (an error).

Real exporters' quirks handled: strings NUL- or space-padded anywhere (labels, units,
descriptions), marker units mm / cm / m converted to metres, more than 255 labels (LABELS2, ...),
a first frame of 0, any marker rate, force-plate groups (their channels are listed, never read as
EMG).

Time and memory are linear in the file's size: the package parses only the header and the
parameter section (at most 128 KiB); the frames are then decoded :data:`CHUNK_BYTES` of the file
at a time with the package's word types, byte order, DEC conversion and analog scales (the same
numbers as its ``read_frames``, which loops in Python once per frame: 13 s for a 2 MB file of
one-marker frames, 0.06 s here) into preallocated float64 arrays (at most 4 x the file's bytes,
plus one block). ``progress`` is called after each block, so a cancel is seen within tens of ms.
"""

import io
import math
import os
import warnings

import numpy as np

from ..errors import Cancelled, SynergistError

MAX_BYTES = 512 * 2 ** 20  # 512 MiB: larger recordings are refused, not read
RATE_HZ = (1.0, 100_000.0)  # sane marker and analog sample rates
CHUNK_BYTES = 4 * 2 ** 20  # frames are decoded (and progress reported) this many file bytes at a time

# Marker units (cleaned, lower case) -> metres per unit.
UNITS_M = {"mm": 1e-3, "millimeter": 1e-3, "millimeters": 1e-3, "millimetre": 1e-3,
           "millimetres": 1e-3, "cm": 1e-2, "centimeter": 1e-2, "centimeters": 1e-2,
           "centimetre": 1e-2, "centimetres": 1e-2, "m": 1.0, "meter": 1.0, "meters": 1.0,
           "metre": 1.0, "metres": 1.0}


class C3DWarning(UserWarning):
    """The file was read, but something in it was odd (the message says what)."""


def clean(text):
    """A string without NUL bytes and without padding at either end."""
    if isinstance(text, bytes):
        text = text.decode("latin-1")
    return str(text).replace("\x00", " ").strip()


def _one_line(exc):
    return " ".join(str(exc).split())[:160]


def _strings(reader, group, name, count=None):
    """A string-array parameter and its continuations (NAME2, NAME3, ...), cleaned."""
    out = []
    for k in range(1, 100):
        param = reader.get(f"{group}:{name}{'' if k == 1 else k}")
        if param is None:
            break
        try:
            values = param.string_array
        except Exception:  # noqa: BLE001 - a malformed string parameter counts as absent
            break
        out += [clean(s) for s in np.ravel(values)]
        if count is not None and len(out) >= count:
            break
    return out[:count] if count is not None else out


def _words(param):
    """The uint16 words of a parameter, or None."""
    if param is None:
        return None
    try:
        return [int(w) for w in np.ravel(param.uint16_array)]
    except Exception:  # noqa: BLE001
        return None


def _claimed_counts(reader, first_frame):
    """{source: frame count} from every place a C3D file states one."""
    h = reader.header
    counts = {}
    if int(h.last_frame) >= int(h.first_frame):
        counts["the header"] = int(h.last_frame) - int(h.first_frame) + 1
    for key, name in (("POINT:FRAMES", "POINT:FRAMES"), ("POINT:LONG_FRAMES", "POINT:LONG_FRAMES")):
        param = reader.get(key)
        if param is None:
            continue
        try:
            value = param.float_value if param.bytes_per_element >= 4 else param.uint16_value
        except Exception:  # noqa: BLE001
            continue
        if np.isfinite(value) and value >= 1:
            counts[name] = int(value)
    words = _words(reader.get("TRIAL:ACTUAL_END_FIELD"))
    if words and len(words) >= 2:
        last = words[0] + words[1] * 65536
        if last >= first_frame:
            counts["TRIAL:ACTUAL_END_FIELD"] = last - first_frame + 1
    # The 16-bit header and POINT:FRAMES saturate at 65535 in longer files: not a disagreement.
    if counts and max(counts.values()) > 0xFFFF:
        for key in ("the header", "POINT:FRAMES"):
            if counts.get(key, 0) >= 0xFFFF - int(h.first_frame):
                del counts[key]
    return counts


def _first_frame(reader):
    words = _words(reader.get("TRIAL:ACTUAL_START_FIELD"))
    if words and len(words) >= 2:
        return words[0] + words[1] * 65536
    return int(reader.header.first_frame)


def _force_plate_channels(reader, n_analog):
    """0-based analog indices that FORCE_PLATFORM:CHANNEL assigns to force plates."""
    param = reader.get("FORCE_PLATFORM:CHANNEL")
    if param is None:
        return set()
    try:
        values = np.ravel(param.int16_array)
    except Exception:  # noqa: BLE001
        return set()
    return {int(v) - 1 for v in values if 1 <= int(v) <= n_analog}


def read(path, progress=None):
    """Read a C3D file; returns a dict of the :class:`~.recordings.Recording` fields.

    ``progress(fraction)`` is called after each block of frames (at most :data:`CHUNK_BYTES` of
    the file, well under a second); it may raise :class:`~synergist.errors.Cancelled` to stop.
    """
    path = str(path)
    try:
        if not os.path.isfile(path):
            raise SynergistError(f"{path}: no such file" if not os.path.exists(path) else f"{path}: not a file")
        size = os.path.getsize(path)
        handle = open(path, "rb")
    except OSError as exc:
        raise SynergistError(f"{path}: cannot read ({exc.strerror or exc})") from None
    with handle:
        return _read(path, handle, size, progress)


def _read(path, handle, size, progress):
    import c3d

    if size < 512:
        raise SynergistError(f"{path}: not a C3D file ({size} bytes, a header alone is 512)")
    if size > MAX_BYTES:
        raise SynergistError(f"{path}: {size / 2 ** 20:.0f} MiB is more than the {MAX_BYTES // 2 ** 20} MiB "
                             "a recording may have (split the trial)")
    head = handle.read(512)
    if head[1] != 80:
        raise SynergistError(f"{path}: not a C3D file (byte 2 is {head[1]}, a C3D file has 80)")
    param_block = head[0]
    start = (param_block - 1) * 512
    if param_block < 2 or start + 4 > size:
        raise SynergistError(f"{path}: corrupt C3D file: the parameter section (block {param_block}) "
                             f"is not inside the file ({size} bytes)")
    handle.seek(start)
    n_param_blocks, processor = handle.read(4)[2:4]
    if processor not in (84, 85, 86):
        raise SynergistError(f"{path}: corrupt C3D file: unknown processor type {processor} "
                             "(84 Intel, 85 DEC, 86 MIPS)")
    param_end = start + 512 * max(1, n_param_blocks)
    # A parameter block count that runs into the data (seen in BTK's samples, e.g.
    # ADemo1_rewrite_c3d_pc_float.c3d: 34 claimed, the data at block 9): the reference readers
    # (the c3d package, BTK, ezc3d) stop the parameters at the header's data start; so do we,
    # once the data start is checked against the file size and the frame count below.
    claimed_blocks = None
    header_data_block = int.from_bytes(head[16:18], "big" if processor == 86 else "little")
    if param_block < header_data_block and start < (header_data_block - 1) * 512 < param_end:
        claimed_blocks, param_end = n_param_blocks, (header_data_block - 1) * 512
    if param_end > size:
        raise SynergistError(f"{path}: corrupt C3D file: the parameter section ends at byte {param_end}, "
                             f"after the end of the file ({size} bytes)")

    # Header and parameters by the c3d package, from those bytes only (at most 128 KiB); its
    # complaints (asserts, "inconsistent ..." warnings) are errors.
    handle.seek(0)
    meta = handle.read(param_end)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            reader = _reader_class()(io.BytesIO(meta))
    except Exception as exc:  # noqa: BLE001 - the package raises many kinds (and asserts) on bad files
        raise SynergistError(f"{path}: corrupt C3D file ({type(exc).__name__}: {_one_line(exc)})") from None
    for w in caught:
        text = str(w.message)
        if "inconsistent" in text.lower():
            raise SynergistError(f"{path}: corrupt C3D file ({_one_line(text)})")

    try:
        n_points = int(reader.point_used)
        n_analog = int(reader.analog_used)
        point_rate = float(reader.point_rate)
        analog_rate = float(reader.analog_rate) if n_analog else 0.0
        scale = float(reader.point_scale)
        data_block = int(reader.header.data_block)
        first_frame = _first_frame(reader)
    except Exception as exc:  # noqa: BLE001
        raise SynergistError(f"{path}: corrupt C3D parameters ({type(exc).__name__}: {_one_line(exc)})") from None
    lo, hi = RATE_HZ
    if not (math.isfinite(point_rate) and lo <= point_rate <= hi):
        raise SynergistError(f"{path}: marker rate {point_rate:g} Hz is outside {lo:g} Hz..{hi:g} Hz")
    per_frame = 0
    if n_analog:
        if not (math.isfinite(analog_rate) and lo <= analog_rate <= hi):
            raise SynergistError(f"{path}: analog rate {analog_rate:g} Hz is outside {lo:g} Hz..{hi:g} Hz")
        ratio = analog_rate / point_rate
        per_frame = int(round(ratio))
        if per_frame < 1 or abs(ratio - per_frame) > 1e-6 * ratio:
            raise SynergistError(f"{path}: analog rate {analog_rate:g} Hz is not a whole multiple of the "
                                 f"marker rate {point_rate:g} Hz")
    for fatal, text in reader.issues:
        if fatal:
            raise SynergistError(f"{path}: corrupt C3D file ({text})")
        warnings.warn(f"{path}: {text}", C3DWarning, stacklevel=4)
    if not math.isfinite(scale) or (scale == 0 and n_points):
        raise SynergistError(f"{path}: corrupt C3D file: POINT:SCALE is {scale}")
    word = 4 if scale < 0 else 2
    frame_bytes = (n_points * 4 + n_analog * per_frame) * word
    if frame_bytes == 0:
        raise SynergistError(f"{path}: corrupt C3D file: a frame holds no data (0 markers, 0 analog channels)")
    if data_block < 2 or data_block <= param_block or (data_block - 1) * 512 < param_end:
        raise SynergistError(f"{path}: corrupt C3D file: the data start (block {data_block}) points into the "
                             f"header or the parameter section (blocks 1..{param_end // 512})")
    offset = (data_block - 1) * 512
    if offset >= size:
        raise SynergistError(f"{path}: corrupt C3D file: the data start (byte {offset}) is after the end of "
                             f"the file ({size} bytes)")
    held = (size - offset) // frame_bytes
    counts = _claimed_counts(reader, first_frame)
    n = _frames_to_read(path, handle, size, offset, frame_bytes, held, counts)
    if claimed_blocks is not None:
        if not counts or held < max(counts.values()) or size - offset - n * frame_bytes >= 512 + frame_bytes:
            raise SynergistError(f"{path}: corrupt C3D file: the parameter section claims {claimed_blocks} blocks "
                                 f"(to block {param_block + claimed_blocks - 1}), past the data start (block "
                                 f"{data_block}), and the data there do not match the frame count")
        warnings.warn(f"{path}: the parameter section claims {claimed_blocks} blocks, past the data start "
                      f"(block {data_block}) that the file size and the {n} frames agree with: parameters "
                      f"read up to block {data_block - 1}", C3DWarning, stacklevel=3)
    try:
        points, analog = _decode(reader, handle, offset, n, n_points, n_analog, per_frame, scale, progress)
    except (SynergistError, Cancelled):
        raise
    except Exception as exc:  # noqa: BLE001
        raise SynergistError(f"{path}: corrupt C3D data ({type(exc).__name__}: {_one_line(exc)})") from None
    if points is None:
        raise SynergistError(f"{path}: truncated C3D file: fewer than {n} frames could be read")

    # Labels, units, descriptions.
    p_labels = _strings(reader, "POINT", "LABELS", n_points)
    p_labels += [f"point{i + 1}" for i in range(len(p_labels), n_points)]
    p_labels = [lab or f"point{i + 1}" for i, lab in enumerate(p_labels)]
    a_labels = _strings(reader, "ANALOG", "LABELS", n_analog)
    a_labels += [f"analog{i + 1}" for i in range(len(a_labels), n_analog)]
    a_labels = [lab or f"analog{i + 1}" for i, lab in enumerate(a_labels)]
    a_units = _strings(reader, "ANALOG", "UNITS", n_analog)
    a_units += [""] * (n_analog - len(a_units))
    a_desc = _strings(reader, "ANALOG", "DESCRIPTIONS", n_analog)
    a_desc += [""] * (n_analog - len(a_desc))
    unit_param = reader.get("POINT:UNITS")
    try:
        unit_file = clean(unit_param.bytes_value) if unit_param is not None else ""
    except Exception:  # noqa: BLE001
        unit_file = ""
    unit = unit_file.lower()
    if n_points and unit not in UNITS_M:
        if unit:
            warnings.warn(f"{path}: unknown marker unit {unit_file!r}: markers left in the file's units",
                          C3DWarning, stacklevel=4)
            point_units = unit_file
        else:
            warnings.warn(f"{path}: no marker unit (POINT:UNITS): read as mm, the C3D default",
                          C3DWarning, stacklevel=4)
            points *= UNITS_M["mm"]
            point_units = "m"
    else:
        points *= UNITS_M.get(unit, 1.0)
        point_units = "m"
    fp = _force_plate_channels(reader, n_analog)
    return dict(path=path, analog=analog, analog_rate=analog_rate if n_analog else 0.0,
                analog_labels=a_labels, analog_units=a_units, analog_descriptions=a_desc,
                points=points, point_rate=point_rate, point_labels=p_labels,
                point_units=point_units, point_units_file=unit_file,
                first_frame=int(first_frame), t0_s=max(first_frame - 1, 0) / point_rate,
                events=_events(reader), force_plate_labels=[a_labels[i] for i in sorted(fp)])


def _reader_class():
    """``c3d.Reader`` whose consistency check records what it finds instead of asserting.

    The package asserts that the header and the parameters agree (an AssertionError on the
    first difference, and none at all under ``python -O``). Here a header that disagrees with
    the parameters on the marker rate or scale is a warning (the parameters are used, as the
    package reads them); a disagreement on the frame layout (marker count, analog samples per
    frame, analog words) or the data start is an error.
    """
    import c3d

    class Reader(c3d.Reader):
        issues = ()

        def _check_metadata(self):
            h = self._header
            issues = []
            if int(h.point_count) != int(self.point_used):
                issues.append((True, f"inconsistent point count: the header says {h.point_count}, "
                                     f"POINT:USED {self.point_used}"))
            if not _close(h.scale_factor, self.point_scale):
                issues.append((False, f"the header's point scale {h.scale_factor:g} differs from "
                                      f"POINT:SCALE {self.point_scale:g}: POINT:SCALE used"))
            if not _close(h.frame_rate, self.point_rate):
                issues.append((False, f"the header's frame rate {h.frame_rate:g} Hz differs from "
                                      f"POINT:RATE {self.point_rate:g} Hz: POINT:RATE used"))
            if self.analog_used:
                ratio = self.analog_rate / self.point_rate if self.point_rate else 0.0
                if not _close(h.analog_per_frame, ratio):
                    issues.append((True, f"inconsistent analog rate: the header says {h.analog_per_frame} "
                                         f"samples a frame, ANALOG:RATE / POINT:RATE = {ratio:g}"))
                elif int(h.analog_count) != int(self.analog_used) * int(h.analog_per_frame):
                    issues.append((True, f"inconsistent analog count: the header says {h.analog_count} "
                                         f"words a frame, ANALOG:USED {self.analog_used} x {h.analog_per_frame}"))
            start = self.get("POINT:DATA_START")
            if start is not None:
                try:
                    value = int(start.uint16_value)
                except Exception:  # noqa: BLE001
                    value = None
                if value is not None and value != int(h.data_block):
                    issues.append((True, f"inconsistent data block: the header says block {h.data_block}, "
                                         f"POINT:DATA_START {value}"))
            self.issues = issues

    return Reader


def _close(a, b, rel=1e-6):
    try:
        a, b = float(a), float(b)
    except (TypeError, ValueError):
        return False
    if not (math.isfinite(a) and math.isfinite(b)):
        return False
    return abs(a - b) <= rel * max(abs(a), abs(b), 1e-12)


def _decode(reader, handle, offset, n, n_points, n_analog, per_frame, scale, progress):
    """Points (n x P x 3, file units, NaN = invalid) and analog (A x n*per_frame) of n frames.

    The frame layout, word types, byte order, DEC floats and analog transform are those of the
    c3d package's ``Reader.read_frames`` (its dtypes, ``DEC_to_IEEE_BYTES`` and
    ``get_analog_transform_parameters``), decoded a block of frames at a time instead of one
    frame per Python iteration (15-50 us a frame there: 13 s for a 2 MB file of one-marker
    frames). The tests check the result against ``read_frames`` on every shared file.
    (None, None) if the file ends early.
    """
    from c3d.c3d import DEC_to_IEEE_BYTES

    dt = reader._dtypes  # noqa: SLF001 - the package's byte order and word types for this file
    is_float = scale < 0
    word = 4 if is_float else 2
    p_bytes = n_points * 4 * word
    frame_bytes = p_bytes + n_analog * per_frame * word
    points = np.empty((n, n_points, 3))
    analog = np.empty((n_analog, n * per_frame))
    if n_analog:
        gen_scale, scales, offsets = reader.get_analog_transform_parameters()
        gain = (np.asarray(scales, dtype=float) * float(gen_scale))[:, None]
        zero = np.asarray(offsets, dtype=float)[:, None]
        if is_float:
            a_type = dt.float32
        else:
            a_type = dt.uint16 if reader.analog_format_unsigned else dt.int16

    def floats(raw_bytes):
        return DEC_to_IEEE_BYTES(raw_bytes.tobytes()) if dt.is_dec else raw_bytes.view(dt.float32)

    chunk = max(1, CHUNK_BYTES // frame_bytes)
    handle.seek(offset)
    for first in range(0, n, chunk):
        k = min(chunk, n - first)
        buf = handle.read(k * frame_bytes)
        if len(buf) < k * frame_bytes:
            return None, None
        rows = np.frombuffer(buf, dtype=np.uint8).reshape(k, frame_bytes)
        if n_points:
            raw_p = np.ascontiguousarray(rows[:, :p_bytes])
            if is_float:
                w = floats(raw_p).reshape(k, n_points, 4)
                # a signalling NaN cast to float64 raises "invalid" (it stays NaN and is marked bad
                # below); as the package, the 4th word cast to int32
                with np.errstate(invalid="ignore"):
                    xyz = w[..., :3].astype(np.float64)
                    residual = w[..., 3].astype(np.int32)
                bad = (residual < 0) | ~np.isfinite(w).all(axis=2)
            else:
                w = raw_p.view(dt.int16).reshape(k, n_points, 4)
                xyz = w[..., :3] * abs(scale)
                bad = w[..., 3] < 0
            xyz[bad] = np.nan  # a residual of -1 (or a non-finite value) marks an invalid sample
            points[first:first + k] = xyz
        if n_analog:
            raw_a = np.ascontiguousarray(rows[:, p_bytes:])
            a = floats(raw_a) if is_float else raw_a.view(a_type)
            with np.errstate(invalid="ignore", over="ignore"):  # NaN / huge samples stay NaN / inf
                a = a.reshape(k * per_frame, n_analog).T.astype(np.float64)
                analog[:, first * per_frame:(first + k) * per_frame] = (a - zero) * gain
        if progress is not None:
            progress((first + k) / n)
    return points, analog


def _frames_to_read(path, handle, size, offset, frame_bytes, held, counts):
    """How many frames to read: what the file holds, checked against what it says."""
    data = size - offset
    if not counts:
        if held < 1:
            raise SynergistError(f"{path}: the C3D file holds no frames ({data} bytes of data, "
                                 f"a frame is {frame_bytes} bytes)")
        return held
    values = sorted(set(counts.values()))
    said = ", ".join(f"{src} {cnt}" for src, cnt in counts.items())
    if held < values[0]:
        more = f"; {said}" if len(values) > 1 else ""
        raise SynergistError(f"{path}: truncated C3D file: {held} of {values[0]} frames could be read "
                             f"({data} bytes of data, a frame is {frame_bytes} bytes{more})")
    if len(values) == 1:
        return values[0]
    # The counts disagree: the largest one whose extra frames the file holds and which are not
    # the zero padding of the last 512-byte block.
    n = values[0]
    for cand in reversed(values[1:]):
        if cand <= held and _any_nonzero(handle, offset + values[0] * frame_bytes, (cand - values[0]) * frame_bytes):
            n = cand
            break
    warnings.warn(f"{path}: the frame counts disagree ({said}); the file holds {n}: read {n} frames",
                  C3DWarning, stacklevel=3)
    return n


def _any_nonzero(handle, start, nbytes, block=2 ** 20):
    """Whether the file holds a byte other than 0 in [start, start + nbytes) (read 1 MiB at a time)."""
    handle.seek(start)
    while nbytes > 0:
        buf = handle.read(min(block, nbytes))
        if not buf:
            return False
        if buf.strip(b"\x00"):
            return True
        nbytes -= len(buf)
    return False


def _events(reader):
    """(label, time_s) from the header event block and the EVENT group."""
    events = []
    try:
        for t, label in reader.header.events:
            events.append((clean(label), float(t)))
    except Exception:  # noqa: BLE001 - an unreadable event block is no events
        pass
    group = reader.get("EVENT")
    if group is not None:
        try:
            labels = [clean(s) for s in np.ravel(group.get("LABELS").string_array)]
            ctx_param = group.get("CONTEXTS")
            contexts = [clean(s) for s in np.ravel(ctx_param.string_array)] if ctx_param is not None else []
            times = np.asarray(group.get("TIMES").float_array, dtype=float)
            times = times.reshape(-1, 2) if times.size else np.zeros((0, 2))  # minutes, seconds
            for i, label in enumerate(labels[: len(times)]):
                ctx = contexts[i] + " " if i < len(contexts) and contexts[i] else ""
                events.append(((ctx + label).strip(), float(times[i, 0] * 60 + times[i, 1])))
        except Exception:  # noqa: BLE001
            pass
    return events
