"""The Chapter 3 study over a batch's results: DIR/batch.json -> a loaded :class:`analysis.study.Study`
(bpy-free), for ``synergist study DIR/batch.json`` (``analysis.study.analyse`` then runs as on a
manifest).

Each trial that is ``done`` (or ``skipped``: done before) gives one study trial: its muscle
activations A (muscles x T) from the trial folder's ``activations.csv`` (``motion-synergies``:
static optimisation, 0..1, ``time_s`` column in s) or else W C of its ``synergies.json``
(``extract``), and its hand-marker trajectory (m) from the trial's input C3D. Subject,
condition, height (m), mass (kg) and hand marker come from the study manifest the batch was
given (``batch_index``); a batch of plain files has none, and that is a one-line error.
Failed trials are left out with a warning.
"""

import csv
import json
import warnings
from pathlib import Path

import numpy as np

from ..errors import SynergistError
from . import batch_index as BI


def is_batch_index(path):
    """Whether ``path`` is a batch.json (by name or by its ``format``)."""
    p = Path(path)
    if p.suffix.lower() != ".json" or not p.is_file():
        return False
    try:
        return BI.read_index(p) is not None
    except SynergistError:
        return False


def _activations(folder, where):
    path = folder / "activations.csv"
    if path.is_file():
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        if len(rows) < 3 or rows[0][0] != "time_s":
            raise SynergistError(f"{path}: expected a time_s column and at least 2 samples")
        muscles = rows[0][1:]
        data = np.array(rows[1:], dtype=float)
        dt = float(np.median(np.diff(data[:, 0])))
        if not dt > 0:
            raise SynergistError(f"{path}: time_s does not increase")
        return muscles, data[:, 1:].T, 1.0 / dt
    path = folder / "synergies.json"
    if path.is_file():
        doc = json.loads(path.read_text())
        W = np.asarray(doc["W"], dtype=float)
        tr = doc["trials"][0]
        return list(doc["muscles"]), W @ np.asarray(tr["C"], dtype=float), float(tr.get("rate") or 100.0)
    raise SynergistError(f"{where}: neither activations.csv (motion-synergies) nor synergies.json (extract) "
                         f"in {folder}")


def _hand(path, marker, where):
    from ..analysis import recordings

    rec = recordings.load(path)
    if rec.points is None or marker not in rec.point_labels:
        raise SynergistError(f"{where}: no hand marker {marker!r} in {path} "
                             f"(markers: {', '.join(rec.point_labels or [])[:200]})")
    scale = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}.get(str(rec.point_units).strip().lower(), 1e-3)
    return rec.points[:, rec.point_labels.index(marker)] * scale, float(rec.point_rate)


def study_from_batch(index_path):
    """batch.json -> a loaded Study (A and hand trajectories filled), ``source`` the index."""
    from ..analysis.study import Study, Trial

    index_path = Path(index_path)
    doc = BI.read_index(index_path)
    out_dir = index_path.parent
    st = None
    used = 0
    for rec in doc["trials"]:
        name = rec.get("name")
        where = f"{index_path}: trial {name}"
        if rec.get("status") not in ("done", "skipped"):
            warnings.warn(f"{where} is {rec.get('status')}: left out of the study")
            continue
        if not rec.get("subject") or not rec.get("condition") or not rec.get("height_m"):
            raise SynergistError(f"{where} has no subject, condition and height_m (batch a study manifest "
                                 f"with file, subject, condition, height_m columns)")
        muscles, A, rate = _activations(out_dir / name, where)
        if st is None:
            st = Study(muscles=muscles, name=f"batch {out_dir.name}", source=str(index_path))
        elif muscles != st.muscles:
            raise SynergistError(f"{where}: muscles {muscles[:4]}... differ from the first trial's "
                                 f"{st.muscles[:4]}... (one arm model per study)")
        hand, marker_rate = _hand(rec["inputs"][0]["path"], rec.get("hand_marker") or "RHAND", where)
        if st.subject(rec["subject"]) is None:
            st.add_subject(rec["subject"], rec["height_m"], rec.get("mass_kg"),
                           hand_marker=rec.get("hand_marker") or "RHAND")
        st.add_trial(rec["subject"], Trial(name=rec.get("trial") or name, condition=rec["condition"],
                                           A=np.clip(A, 0.0, None), rate_hz=rate, hand_m=hand,
                                           marker_rate_hz=marker_rate, file=rec["inputs"][0]["path"]))
        used += 1
    if st is None:
        raise SynergistError(f"{index_path}: no done trial to study")
    return st
