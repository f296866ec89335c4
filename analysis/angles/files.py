"""Files of the joint angles: angles.csv, angles.json, angles.mot, angles.png (bpy-free).

- ``angles.csv``: ``time_s`` and one ``<dof>_deg`` column per DoF (degrees; NaN where a marker
  was missing for longer than the gap limit), in the order of :data:`.joint_angles.DOFS`.
- ``angles.json``: side, marker set and map, rate (Hz), filter cut-off (Hz), glenohumeral
  method, conventions per column, ``max_deg`` / ``min_deg`` per column, events (``release_s``
  from the hand-speed peak, ``foot_plant_s`` when detected), long gaps, source.
- ``angles.mot``: the same columns as an OpenSim motion file (Storage format, ``inDegrees=yes``,
  tab separated; NaN written as ``nan``).
- ``angles.png``: the angles against time (matplotlib, Agg), release marked.
"""

import csv
import io
import json
from pathlib import Path

import numpy as np

from .poi import points_of_interest

from ...errors import SynergistError
from .joint_angles import CONVENTIONS, DOFS, ISB_DOFS, PLAUSIBLE_DEG, THROW_DOFS


def _columns(ja, dofs=DOFS):
    return [(f"{d}_deg", np.degrees(ja.angles[d])) for d in dofs]


def write_csv(ja, path):
    cols = _columns(ja)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["time_s"] + [c for c, _ in cols])
    for i, t in enumerate(ja.time_s):
        w.writerow([f"{t:.6f}"] + [("nan" if not np.isfinite(v[i]) else f"{v[i]:.4f}") for _, v in cols])
    Path(path).write_text(buf.getvalue(), encoding="utf-8")
    return str(path)


def summary(ja):
    """The angles.json content (a JSON-ready dict)."""
    stats = {}
    for name, v in _columns(ja):
        ok = np.isfinite(v)
        stats[name] = {"max_deg": float(np.max(v[ok])) if ok.any() else None,
                       "min_deg": float(np.min(v[ok])) if ok.any() else None}
    return {
        "source": ja.source,
        "side": ja.side,
        "marker_set": ja.marker_set,
        "marker_map": ja.marker_map,
        "rate_hz": ja.rate_hz,
        "n_frames": int(len(ja.time_s)),
        "t0_s": float(ja.time_s[0]) if len(ja.time_s) else 0.0,
        "lowpass": ({"type": "Butterworth, 2nd order forwards and backwards (zero phase)",
                     "cutoff_hz": ja.cutoff_hz} if ja.cutoff_hz else None),
        "glenohumeral_centre": {"method": ja.gh_method, "note": ja.gh_note},
        "peak_hand_speed_mps": ja.peak_hand_speed_mps,
        "conventions": {f"{d}_deg": CONVENTIONS[d] for d in DOFS},
        "max_deg": {k: v["max_deg"] for k, v in stats.items()},
        "min_deg": {k: v["min_deg"] for k, v in stats.items()},
        "events": dict(ja.events),
        "poi": points_of_interest(ja),
        "event_notes": dict(ja.event_notes),
        "long_gaps": [{"marker": m, "start_s": a, "stop_s": b} for m, a, b in ja.gaps],
        "units": "angles in degrees, time in s",
    }


def write_json(ja, path):
    Path(path).write_text(json.dumps(summary(ja), indent=2, allow_nan=False), encoding="utf-8")
    return str(path)


def write_mot(ja, path, name="angles"):
    cols = _columns(ja)
    lines = [name, "version=1", f"nRows={len(ja.time_s)}", f"nColumns={len(cols) + 1}",
             "inDegrees=yes", "endheader", "\t".join(["time"] + [d for d in DOFS])]
    for i, t in enumerate(ja.time_s):
        lines.append("\t".join([f"{t:.6f}"] + [("nan" if not np.isfinite(v[i]) else f"{v[i]:.4f}")
                                              for _, v in cols]))
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
    return str(path)


def write_png(ja, path):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 7), dpi=100)
    FigureCanvasAgg(fig)
    groups = [("ISB (Wu et al. 2005)", ISB_DOFS), ("throwing conventions", THROW_DOFS + ("elbow_flexion",))]
    for k, (title, dofs) in enumerate(groups):
        ax = fig.add_subplot(2, 1, k + 1)
        for d in dofs:
            ax.plot(ja.time_s, np.degrees(ja.angles[d]), label=d, lw=1.2)
        if "release_s" in ja.events:
            ax.axvline(ja.events["release_s"], color="k", ls="--", lw=0.8, label="release")
        if "foot_plant_s" in ja.events:
            ax.axvline(ja.events["foot_plant_s"], color="grey", ls=":", lw=0.8, label="foot plant")
        ax.set_ylabel("angle (deg)")
        ax.set_title(f"{Path(ja.source).name or 'trial'}: {ja.side} arm, {title}", fontsize=10)
        ax.legend(fontsize=7, ncol=4, loc="best")
        ax.grid(alpha=0.3)
    fig.axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(str(path), format="png")
    return str(path)


def write_all(ja, out_dir):
    """angles.csv, angles.json, angles.mot and angles.png in ``out_dir``; returns their paths."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SynergistError(f"{out}: cannot create the output folder ({exc.strerror or exc})") from None
    return {"csv": write_csv(ja, out / "angles.csv"), "json": write_json(ja, out / "angles.json"),
            "mot": write_mot(ja, out / "angles.mot"), "png": write_png(ja, out / "angles.png")}


def read_csv(path):
    """(time_s, {dof: rad array}) from an angles.csv; every value checked (one-line errors).

    Columns other than ``time_s`` must be ``<dof>_deg`` of a known DoF; ``nan`` marks a gap.
    Values outside :data:`.joint_angles.PLAUSIBLE_DEG` are refused with file, line and column.
    """
    path = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise SynergistError(f"{path}: cannot read ({exc})") from None
    rows = [r for r in csv.reader(io.StringIO(text)) if any(c.strip() for c in r)]
    if len(rows) < 3:
        raise SynergistError(f"{path}: an angles CSV needs a header and at least 2 rows")
    header = [h.strip() for h in rows[0]]
    if "time_s" not in header:
        raise SynergistError(f"{path}: no 'time_s' column (columns: {', '.join(header)[:200]})")
    dofs = {}
    for j, h in enumerate(header):
        if h == "time_s":
            continue
        d = h[:-4] if h.endswith("_deg") else None
        if d not in PLAUSIBLE_DEG:
            raise SynergistError(f"{path}: column {h!r} is not <dof>_deg of a known DoF "
                                 f"({', '.join(DOFS)})")
        dofs[d] = j
    if not dofs:
        raise SynergistError(f"{path}: no angle columns (<dof>_deg)")
    width = len(header)
    vals = np.empty((len(rows) - 1, width))
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != width:
            raise SynergistError(f"{path}: line {r} has {len(row)} fields, the header has {width}")
        for j, c in enumerate(row):
            try:
                vals[r - 2, j] = float(c)
            except ValueError:
                raise SynergistError(f"{path}: line {r}, column {header[j]!r}: {c!r} is not a number") from None
    t = vals[:, header.index("time_s")]
    if not np.all(np.isfinite(t)):
        r = int(np.argmax(~np.isfinite(t)))
        raise SynergistError(f"{path}: line {r + 2}: time_s is not a finite number")
    dt = np.diff(t)
    if np.any(dt <= 0):
        r = int(np.argmax(dt <= 0))
        raise SynergistError(f"{path}: line {r + 3}: time_s does not increase ({t[r]} -> {t[r + 1]} s)")
    out = {}
    for d, j in dofs.items():
        v = vals[:, j]
        lo, hi = PLAUSIBLE_DEG[d]
        bad = np.isinf(v) | (np.isfinite(v) & ((v < lo) | (v > hi)))
        if bad.any():
            r = int(np.argmax(bad))
            raise SynergistError(f"{path}: line {r + 2}, column {header[j]!r}: {v[r]:g} deg is outside "
                                 f"the plausible range {lo:g} to {hi:g} deg")
        if np.isnan(v).all():
            raise SynergistError(f"{path}: column {header[j]!r} has no values")
        out[d] = np.radians(v)
    return t, out

