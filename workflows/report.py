"""Honest reports of simulate / adapt / optimise runs (bpy-free).

A report says what was compared and how: the simulated and target trajectories (in the JSON
and in a CSV beside it, degrees), the r^2 definition, what stopped each solver (iterations and
reason; a stop after 0 iterations is flagged), how W and C were scaled, and which settings were
the shared defaults (``defaults.py``). Angles are radians inside, degrees in files.
"""

import csv
from pathlib import Path

import numpy as np

from ..sim.thesis.description import DOFS

R2_DEFINITION = ("r^2 = 1 - sum_k (q_sim(t_k) - q_target(t_k))^2 / sum_k (q_target(t_k) - mean_k q_target)^2 "
                 "per DoF over the target samples t_k (thesis Eq 2.12, SS_tot about the target mean; "
                 "analysis.metrics.r2): 1 is a perfect match, 0 no better than the mean, negative worse")


def trajectories(t_s, q_sim, q_target, C=None, target_idx=None):
    """JSON-ready trajectories: ``time_s``, ``frame`` (1-based), per DoF ``<dof>_sim_deg`` and
    ``<dof>_target_deg`` (None where a sample is not a target), and ``c<i>`` when C is given."""
    t = np.asarray(t_s, dtype=float)
    q_sim = np.degrees(np.asarray(q_sim, dtype=float))
    T = len(t)
    tgt = np.full((T, len(DOFS)), np.nan)
    if target_idx is None:
        tgt[:] = np.degrees(np.asarray(q_target, dtype=float))
    else:
        tgt[np.asarray(target_idx, dtype=int)] = np.degrees(np.asarray(q_target, dtype=float))
    out = {"time_s": [round(float(x), 6) for x in t], "frame": list(range(1, T + 1))}
    for j, d in enumerate(DOFS):
        out[f"{d}_sim_deg"] = [round(float(x), 4) for x in q_sim[:, j]]
        out[f"{d}_target_deg"] = [None if not np.isfinite(x) else round(float(x), 4) for x in tgt[:, j]]
    if C is not None:
        for i, row in enumerate(np.asarray(C, dtype=float), start=1):
            out[f"c{i}"] = [round(float(x), 6) for x in row]
    return out


def write_csv(path, traj):
    """Write the :func:`trajectories` dict as a CSV (one row per sample); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    keys = list(traj)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(keys)
        for row in zip(*(traj[k] for k in keys)):
            w.writerow(["" if v is None else v for v in row])
    return path


def csv_beside(json_path, suffix="trajectories"):
    """``R.json`` -> ``R.trajectories.csv`` (the CSV written beside a report)."""
    p = Path(json_path)
    return p.with_name(f"{p.stem}.{suffix}.csv")


def stop(iterations, reason, allow_no_progress=False):
    """{iterations, reason, no_progress, warning}: a stop after 0 iterations is a warning
    (and, unless ``allow_no_progress``, a failed run for the verbs)."""
    it = None if iterations is None else int(iterations)
    no_progress = it == 0
    warning = None
    if no_progress:
        warning = (f"the solver stopped after 0 iterations ({reason}): the result is the start; "
                   + ("allowed (--allow-no-progress)" if allow_no_progress else
                      "pass --allow-no-progress to accept it"))
    return {"iterations": it, "reason": str(reason), "no_progress": no_progress, "warning": warning}


def r2_rows(table):
    """Table 4.2 rows as printable lines: ``stage  shoulder 0.1234  elbow ...``."""
    return [f"{row['stage']:<50} " + "  ".join(
        f"{d} {row[d]:.4f}" if row.get(d) is not None and np.isfinite(row[d]) else f"{d} n/a" for d in DOFS)
        for row in table]


THESIS_TABLE_4_2 = {
    "after parameter adaptation": {2: {"shoulder": 0.8939, "elbow": 0.8843, "wrist": 0.2732},
                                   5: {"shoulder": 0.8971, "elbow": 0.8904, "wrist": None}},
    "after c_i optimisation + filter": {2: {"shoulder": 0.8859, "elbow": 0.9489, "wrist": 0.6746},
                                        5: {"shoulder": 0.9268, "elbow": 0.9420, "wrist": 0.8136}},
}
