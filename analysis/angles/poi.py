"""Pitching "points of interest" from the joint angles (bpy-free): the values pitching labs report.

Windows (times from the angles' own events, ``release_s`` = hand-speed peak, ``foot_plant_s`` when
detected):

- throwing phase: the last :data:`THROW_WINDOW_S` (0.3 s) before release, where the elbow peak and
  the layback of a pitch lie (a whole-clip maximum catches the wind-up instead);
- velocities: the throwing phase and :data:`AFTER_RELEASE_S` (0.1 s) after release (the elbow
  extends and the humerus rotates internally through release);
- torso rotation velocity: the thorax's rotation about the lab vertical (the mean of its ISB Y
  axis over the clip), from foot plant (or the throwing phase's start) to release.

Definitions (degrees, degrees per second): ``peak_elbow_flexion_deg`` and
``peak_shoulder_external_rotation_deg`` (layback; its time ``mer_s``) the maxima in the throwing
phase; ``peak_elbow_extension_velocity_deg_s`` the largest decrease rate of elbow flexion,
``peak_shoulder_internal_rotation_velocity_deg_s`` of shoulder external rotation,
``peak_torso_rotation_velocity_deg_s`` the largest |rate| of the thorax's heading; ``at_foot_plant``,
``at_release``, ``at_mer``: elbow flexion, forearm pronation, shoulder abduction, horizontal
abduction and external rotation there. Rates are central differences of the once-filtered angles
(the ``angles`` verb's low-pass); the dataset's reference values come from another pipeline
(Visual3D, its own filters and sign conventions), so small offsets are expected.
"""

import numpy as np

THROW_WINDOW_S = 0.3
AFTER_RELEASE_S = 0.1
AT_EVENT = ("elbow_flexion", "forearm_pronation", "shoulder_abduction", "shoulder_horizontal_abduction",
            "shoulder_external_rotation")


def _window(t, lo, hi):
    return np.flatnonzero((t >= lo - 1e-9) & (t <= hi + 1e-9))


def _peak(x, idx):
    v = x[idx]
    ok = np.isfinite(v)
    if not ok.any():
        return None, None
    k = idx[ok][int(np.argmax(v[ok]))]
    return float(x[k]), k


def _at(ja, t_s):
    if t_s is None:
        return None
    k = int(np.argmin(np.abs(ja.time_s - t_s)))
    out = {}
    for d in AT_EVENT:
        if d in ja.angles:
            v = float(np.degrees(ja.angles[d][k]))
            out[f"{d}_deg"] = v if np.isfinite(v) else None
    return out


def _rate_deg_s(x_rad, dt):
    return np.degrees(np.gradient(np.asarray(x_rad, dtype=float), dt))


def _heading_rad(axes):
    """The thorax's heading about the lab vertical (T,) rad, unwrapped; axes T x 3 x 3 (columns X, Y, Z)."""
    up = np.nanmean(axes[:, :, 1], axis=0)
    up /= np.linalg.norm(up)
    ref = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = ref - up * (ref @ up)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    x = axes[:, :, 0]  # anterior
    h = np.arctan2(x @ e2, x @ e1)
    ok = np.isfinite(h)
    h[ok] = np.unwrap(h[ok])
    return h


def points_of_interest(ja):
    """The ``poi`` block of angles.json (see the module doc); None without a release event."""
    rel = ja.events.get("release_s")
    if rel is None or len(ja.time_s) < 3:
        return None
    t = np.asarray(ja.time_s, dtype=float)
    dt = 1.0 / float(ja.rate_hz)
    throw = _window(t, rel - THROW_WINDOW_S, rel)
    vel = _window(t, rel - THROW_WINDOW_S, rel + AFTER_RELEASE_S)
    fp = ja.events.get("foot_plant_s")
    out = {"windows": {"throwing_phase_s": [float(rel - THROW_WINDOW_S), float(rel)],
                       "velocities_s": [float(rel - THROW_WINDOW_S), float(rel + AFTER_RELEASE_S)]},
           "release_s": float(rel), "foot_plant_s": None if fp is None else float(fp)}
    elbow, _ = _peak(np.degrees(ja.angles["elbow_flexion"]), throw)
    er, k_mer = _peak(np.degrees(ja.angles["shoulder_external_rotation"]), throw)
    out["peak_elbow_flexion_deg"] = elbow
    out["peak_shoulder_external_rotation_deg"] = er
    out["mer_s"] = None if k_mer is None else float(t[k_mer])
    out["peak_elbow_extension_velocity_deg_s"] = _peak(-_rate_deg_s(ja.angles["elbow_flexion"], dt), vel)[0]
    out["peak_shoulder_internal_rotation_velocity_deg_s"] = _peak(
        -_rate_deg_s(ja.angles["shoulder_external_rotation"], dt), vel)[0]
    torso = None
    if ja.thorax_axes is not None and np.isfinite(ja.thorax_axes).any():
        lo = fp if fp is not None and fp < rel else rel - THROW_WINDOW_S
        torso = _peak(np.abs(_rate_deg_s(_heading_rad(np.asarray(ja.thorax_axes, dtype=float)), dt)),
                      _window(t, lo, rel))[0]
        out["windows"]["torso_rotation_s"] = [float(lo), float(rel)]
    out["peak_torso_rotation_velocity_deg_s"] = torso
    out["at_foot_plant"] = _at(ja, fp)
    out["at_release"] = _at(ja, rel)
    out["at_mer"] = None if k_mer is None else _at(ja, float(t[k_mer]))
    return out
