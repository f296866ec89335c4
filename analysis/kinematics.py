"""Task-space release features of a throw (thesis 3.3, Eq 3.1-3.4) (bpy-free).

- t_rel: the time of maximum hand-marker speed (s); v: that speed (m/s) (Eq 3.3);
- h: hand-marker height (z, up) at t_rel over the subject's height (Eq 3.4).
Per subject the feature vector holds the means per condition (Eq 3.1); across subjects the
means of those (Eq 3.2).
"""

from dataclasses import dataclass

import numpy as np

from ..errors import SynergistError
from . import stats


@dataclass
class Release:
    """Release features of one trial."""

    t_rel_s: float  # time of maximum hand speed, s from the first frame
    index: int  # frame of t_rel
    v_mps: float  # hand speed at release, m/s
    h_ratio: float  # hand height at release / subject height (1)
    height_m: float  # hand height at release, m


def fill_gaps(positions, what="hand marker"):
    """Linearly interpolate NaN frames (occlusions) of a T x 3 trajectory, per axis."""
    p = np.array(positions, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise SynergistError(f"{what}: expected T x 3 positions, got shape {p.shape}")
    ok = np.all(np.isfinite(p), axis=1)
    if ok.sum() < 2:
        raise SynergistError(f"{what}: fewer than 2 frames with a position")
    if not ok.all():
        t = np.arange(p.shape[0])
        for j in range(3):
            p[~ok, j] = np.interp(t[~ok], t[ok], p[ok, j])
    return p


def hand_speed(positions, rate_hz):
    """Speed (m/s) of a T x 3 trajectory (m) sampled at rate_hz, by central differences."""
    if not rate_hz > 0:
        raise SynergistError(f"hand speed: the marker rate must be positive, got {rate_hz} Hz")
    p = fill_gaps(positions)
    vel = np.gradient(p, 1.0 / float(rate_hz), axis=0)
    return np.linalg.norm(vel, axis=1)


def release(positions, rate_hz, subject_height_m, up_axis=2):
    """Release features (Eq 3.3-3.4) of one trial's hand-marker trajectory (T x 3, m)."""
    if not subject_height_m > 0:
        raise SynergistError(f"release: the subject height must be positive, got {subject_height_m} m")
    p = fill_gaps(positions)
    speed = hand_speed(p, rate_hz)
    k = int(np.argmax(speed))
    z = float(p[k, up_axis])
    return Release(t_rel_s=k / float(rate_hz), index=k, v_mps=float(speed[k]),
                   h_ratio=z / float(subject_height_m), height_m=z)


def feature_vector(releases, conditions):
    """Eq 3.1 for one subject: the means of v and h per condition.

    ``releases``: dict condition -> list of :class:`Release`; ``conditions`` sets the order.
    Returns {"v_mps": {cond: mean}, "h_ratio": {cond: mean}, "v_sd": ..., "h_sd": ...,
    "vector": [v_c1, v_c2, ..., h_c1, h_c2, ...]}.
    """
    out = {"v_mps": {}, "h_ratio": {}, "v_sd": {}, "h_sd": {}}
    for cond in conditions:
        rel = releases.get(cond) or []
        if not rel:
            raise SynergistError(f"feature vector: no trials for condition {cond!r}")
        out["v_mps"][cond], out["v_sd"][cond] = stats.mean_sd([r.v_mps for r in rel])
        out["h_ratio"][cond], out["h_sd"][cond] = stats.mean_sd([r.h_ratio for r in rel])
    out["vector"] = [out["v_mps"][c] for c in conditions] + [out["h_ratio"][c] for c in conditions]
    return out


def feature_vector_all(vectors, conditions):
    """Eq 3.2: the means over subjects of their Eq 3.1 vectors (a list of feature_vector dicts)."""
    if not vectors:
        raise SynergistError("feature vector (all subjects): no subjects")
    out = {"v_mps": {}, "h_ratio": {}, "v_sd": {}, "h_sd": {}}
    for cond in conditions:
        out["v_mps"][cond], out["v_sd"][cond] = stats.mean_sd([f["v_mps"][cond] for f in vectors])
        out["h_ratio"][cond], out["h_sd"][cond] = stats.mean_sd([f["h_ratio"][cond] for f in vectors])
    out["vector"] = [out["v_mps"][c] for c in conditions] + [out["h_ratio"][c] for c in conditions]
    return out
