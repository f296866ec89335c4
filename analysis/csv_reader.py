"""Guarded CSV reading: a ``time`` column in seconds and one column per channel (bpy-free).

Bounded whatever the file holds: the file is at most :data:`MAX_BYTES`, each line at most
:data:`MAX_LINE_CHARS` characters (read with a limit, so a file without line breaks is never
read whole), each field at most :data:`MAX_FIELD_CHARS`, at most :data:`MAX_COLUMNS` columns;
values go straight into a float64 buffer (8 bytes per value, at most about 4 x the file's
bytes). The sample rate (1 / median time step) must lie in :data:`RATE_HZ` and the steps be
equal within 1 %. UTF-8 with or without a byte-order mark; a NUL byte or another encoding is a
one-line error with the line number.
"""

import array
import csv
import math
import os

import numpy as np

from ..errors import Cancelled, SynergistError

MAX_BYTES = 256 * 2 ** 20  # 256 MiB
MAX_LINE_CHARS = 1 << 20
MAX_FIELD_CHARS = 64
MAX_COLUMNS = 4096
RATE_HZ = (1.0, 100_000.0)
PROGRESS_EVERY = 20_000  # lines between progress calls


def _lines(path, handle, counter):
    """The file's lines as text, each read with a length limit and decoded on its own (so a
    decoding error names its line); counter = [line number, bytes read]."""
    while True:
        raw = handle.readline(MAX_LINE_CHARS + 1)
        if not raw:
            return
        counter[0] += 1
        counter[1] += len(raw)
        if len(raw) > MAX_LINE_CHARS:
            raise SynergistError(f"{path}: line {counter[0]} is longer than {MAX_LINE_CHARS} characters "
                                 "(not a CSV of numbers)")
        if b"\x00" in raw:
            raise SynergistError(f"{path}: line {counter[0]} holds NUL bytes (a binary file, not a CSV)")
        try:
            line = raw.decode("utf-8-sig" if counter[0] == 1 else "utf-8")
        except UnicodeDecodeError as exc:
            raise SynergistError(f"{path}: line {counter[0]} is not UTF-8 text ({exc.reason})") from None
        yield line


def read(path, time_column="time", progress=None):
    """Read a CSV; returns a dict of the :class:`~.recordings.Recording` fields."""
    path = str(path)
    try:
        size = os.path.getsize(path)
    except OSError as exc:
        raise SynergistError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if size > MAX_BYTES:
        raise SynergistError(f"{path}: {size / 2 ** 20:.0f} MiB is more than the {MAX_BYTES // 2 ** 20} MiB "
                             "a CSV recording may have (split the trial or store it as C3D)")
    dialect = csv.excel_tab if path.lower().endswith(".tsv") else csv.excel
    line_no = [0, 0]  # line number, bytes read
    try:
        handle = open(path, "rb")
    except OSError as exc:
        raise SynergistError(f"{path}: cannot read ({exc.strerror or exc})") from None
    values = array.array("d")
    rows_at = array.array("q")  # the line number of each data row
    header = None
    n_rows = 0
    with handle:
        try:
            for row in csv.reader(_lines(path, handle, line_no), dialect):
                if not any(c.strip() for c in row):
                    continue
                if header is None:
                    header = [h.strip() for h in row]
                    if len(header) > MAX_COLUMNS:
                        raise SynergistError(f"{path}: {len(header)} columns, more than {MAX_COLUMNS}")
                    width = len(header)
                    if time_column.lower() not in [h.lower() for h in header]:
                        raise SynergistError(f"{path}: no {time_column!r} column "
                                             f"(columns: {', '.join(header)[:200]})")
                    continue
                if len(row) != width:
                    raise SynergistError(f"{path}: line {line_no[0]} has {len(row)} fields, the header has {width}")
                for k, cell in enumerate(row):
                    if len(cell) > MAX_FIELD_CHARS:
                        raise SynergistError(f"{path}: line {line_no[0]}, column {header[k]!r}: a field of "
                                             f"{len(cell)} characters is not a number")
                    try:
                        x = float(cell)
                    except ValueError:
                        raise SynergistError(f"{path}: line {line_no[0]}: {cell!r} is not a number") from None
                    if not math.isfinite(x):
                        raise SynergistError(f"{path}: line {line_no[0]}, column {header[k]!r}: "
                                             f"non-finite value {x}")
                    values.append(x)
                rows_at.append(line_no[0])
                n_rows += 1
                if progress is not None and n_rows % PROGRESS_EVERY == 0:
                    progress(min(1.0, line_no[1] / max(size, 1)))
        except csv.Error as exc:
            raise SynergistError(f"{path}: line {line_no[0]}: {exc}") from None
        except (SynergistError, Cancelled):
            raise
    if header is None or n_rows < 1:
        raise SynergistError(f"{path}: empty CSV (a header and at least one row are needed)")
    lower = [h.lower() for h in header]
    it = lower.index(time_column.lower())
    data = np.frombuffer(values, dtype=np.float64).reshape(n_rows, width)
    t = data[:, it]
    if n_rows < 2:
        raise SynergistError(f"{path}: only one sample")
    dt = np.diff(t)
    if (dt <= 0).any():
        r = int(np.argmax(dt <= 0))
        raise SynergistError(f"{path}: time is not increasing at line {rows_at[r + 1]} ({t[r]} -> {t[r + 1]} s)")
    step = float(np.median(dt))
    rate = 1.0 / step
    lo, hi = RATE_HZ
    if not lo <= rate <= hi:
        raise SynergistError(f"{path}: sample rate {rate:g} Hz (time step {step:g} s) is outside "
                             f"{lo:g} Hz..{hi:g} Hz: is the {header[it]!r} column in seconds?")
    if np.max(np.abs(dt - step)) > 0.01 * step:
        r = int(np.argmax(np.abs(dt - step)))
        raise SynergistError(f"{path}: uneven time step at line {rows_at[r + 1]} ({dt[r]:.6g} s, "
                             f"median {step:.6g} s)")
    labels = [h for i, h in enumerate(header) if i != it]
    analog = np.delete(data, it, axis=1).T.copy()
    return dict(path=path, analog=analog, analog_rate=rate, analog_labels=labels,
                analog_units=[""] * len(labels), analog_descriptions=[""] * len(labels),
                t0_s=float(t[0]))
