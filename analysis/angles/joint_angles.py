"""Joint angles of the arm from markers (ISB, Wu et al. 2005) and the throwing conventions (bpy-free).

Every angle is in rad inside (files hold degrees). Sequences (intrinsic, scipy's upper-case
letters, :class:`scipy.spatial.transform.Rotation`), for a right arm or a mirrored left arm:

- shoulder (humerus relative to the thorax), ISB Y-X-Y: ``shoulder_plane`` (plane of
  elevation, about the thorax Y: 0 = abduction in the frontal plane, +90 deg = forward
  flexion), ``shoulder_elevation`` (about the rotated X; ISB's negative rotation, reported
  positive: 0 = arm along the trunk), ``shoulder_rotation`` (about the humerus Y, internal
  rotation positive). The branch with elevation >= 0 is taken; plane and rotation are
  unwrapped in time, so they are continuous but undefined alone when the elevation is near 0.
- elbow (forearm relative to the humerus), ISB Z-X-Y: ``elbow_flexion`` (about the humerus Z,
  0 = straight arm, flexion positive), the carrying angle (about X, not exported),
  ``forearm_pronation`` (about the forearm Y, pronation positive, 0 = the forearm frame aligned
  with the humerus frame, i.e. palm forward in the anatomical position).
- wrist (hand relative to the forearm), ISB Z-X-Y: ``wrist_flexion`` (palmar flexion positive),
  ``wrist_deviation`` (ulnar deviation positive).
- throwing (pitching biomechanics; the same Y-X-Y decomposition as the OpenBiomechanics
  Visual3D model's Z-Y-Z in its own axes, its signs adjusted as the dataset reports them):
  ``shoulder_abduction`` = the elevation, ``shoulder_horizontal_abduction`` = minus the plane
  of elevation (0 = arm in the thorax's frontal plane, positive behind it),
  ``shoulder_external_rotation`` = minus the axial rotation of the same Y-X-Y sequence, with
  the humerus frame taken from the forearm plane (ISB's humerus option 2, :mod:`.frames`), as
  pitching biomechanics defines it: 0 = forearm pointing forward with the arm abducted 90 deg
  and the elbow flexed 90 deg; 90 = forearm vertical; its peak is the "layback". Undefined
  near full elbow extension. Elbow flexion is the ISB one. (The OBP dataset reports forearm
  pronation from the neutral, thumb-up position: about ``forearm_pronation`` - 90 deg.)

Side ``auto``: the arm whose hand marker reaches the higher peak speed (the throwing arm).
Release: the time of peak hand-marker speed (thesis Eq 3.3, :func:`analysis.kinematics.hand_speed`).
"""

import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ...errors import SynergistError
from .. import kinematics
from . import frames as fr
from . import markersets
from .events import foot_plant
from .markers import DEFAULT_CUTOFF_HZ, DEFAULT_MAX_GAP_S, AngleWarning, prepare

ISB_DOFS = ("shoulder_plane", "shoulder_elevation", "shoulder_rotation", "elbow_flexion",
            "forearm_pronation", "wrist_flexion", "wrist_deviation")
THROW_DOFS = ("shoulder_abduction", "shoulder_horizontal_abduction", "shoulder_external_rotation")
DOFS = ISB_DOFS + THROW_DOFS

CONVENTIONS = {
    "shoulder_plane": "humerus/thorax ISB Y-X-Y, 1st angle (about thorax Y); 0 = abduction, +90 = forward flexion",
    "shoulder_elevation": "humerus/thorax ISB Y-X-Y, 2nd angle (about X'), sign flipped: elevation positive, 0 = arm down",
    "shoulder_rotation": "humerus/thorax ISB Y-X-Y, 3rd angle (about humerus Y); internal rotation positive",
    "elbow_flexion": "forearm/humerus ISB Z-X-Y, 1st angle (about humerus Z); flexion positive, 0 = straight",
    "forearm_pronation": "forearm/humerus ISB Z-X-Y, 3rd angle (about forearm Y); pronation positive, 0 = palm forward",
    "wrist_flexion": "hand/forearm ISB Z-X-Y, 1st angle (about forearm Z); palmar flexion positive",
    "wrist_deviation": "hand/forearm ISB Z-X-Y, 2nd angle (about X'); ulnar deviation positive",
    "shoulder_abduction": "throwing convention: = shoulder_elevation (Y-X-Y 2nd angle, positive)",
    "shoulder_horizontal_abduction": "throwing convention: = -shoulder_plane (0 = frontal plane, + behind it)",
    "shoulder_external_rotation": "throwing convention: -(Y-X-Y 3rd angle) with the humerus frame from the forearm plane "
                                  "(ISB humerus option 2); 0 = forearm forward at 90/90, layback positive",
}

# Plausible ranges (deg) for values read from files; anything outside is a one-line error.
PLAUSIBLE_DEG = {
    "shoulder_plane": (-270.0, 270.0), "shoulder_elevation": (-10.0, 190.0),
    "shoulder_rotation": (-270.0, 270.0), "elbow_flexion": (-40.0, 190.0),
    "forearm_pronation": (-270.0, 270.0), "wrist_flexion": (-150.0, 150.0),
    "wrist_deviation": (-100.0, 100.0), "shoulder_abduction": (-10.0, 190.0),
    "shoulder_horizontal_abduction": (-270.0, 270.0), "shoulder_external_rotation": (-270.0, 270.0),
}


@dataclass
class JointAngles:
    """Angles (rad) of one arm: ``angles[dof]`` is a length-T array on ``time_s`` (s)."""

    time_s: np.ndarray
    angles: dict
    side: str
    rate_hz: float
    marker_set: str = ""
    marker_map: dict = field(default_factory=dict)
    cutoff_hz: float = None
    gh_method: str = "offset"
    gh_note: str = ""
    events: dict = field(default_factory=dict)  # name -> time_s
    event_notes: dict = field(default_factory=dict)  # name -> how it was found
    peak_hand_speed_mps: dict = field(default_factory=dict)  # side -> m/s
    gaps: list = field(default_factory=list)  # [(marker, start_s, stop_s)] long gaps only
    source: str = ""
    thorax_origin_m: np.ndarray = None  # T x 3: IJ in lab coordinates (m), unmirrored
    thorax_axes: np.ndarray = None  # T x 3 x 3: ISB thorax X, Y, Z (columns) in lab coordinates

    def deg(self, dof):
        return np.degrees(self.angles[dof])

    def q(self, dofs=ISB_DOFS):
        """Angles stacked as len(dofs) x T (rad)."""
        return np.stack([self.angles[d] for d in dofs])


def _continuous(a):
    """Unwrap a time series of angles (rad) and shift it by 2 pi k so its median is in (-pi, pi]."""
    out = np.array(a, dtype=float)
    ok = np.isfinite(out)
    if ok.sum() < 2:
        return out
    out[ok] = np.unwrap(out[ok])
    k = np.round(np.median(out[ok]) / (2 * np.pi))
    return out - 2 * np.pi * k


def _euler(R_prox, R_dist, seq):
    """Intrinsic Euler/Cardan angles (T x 3, rad) of R_dist relative to R_prox; NaN where a frame is."""
    R = np.einsum("tji,tjk->tik", R_prox, R_dist)
    ok = np.all(np.isfinite(R), axis=(1, 2))
    out = np.full((len(R), 3), np.nan)
    if ok.any():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # gimbal lock: scipy warns, angles stay valid
            out[ok] = Rotation.from_matrix(R[ok]).as_euler(seq)
    return out


def _shoulder(R_thorax, R_humerus):
    yxy = _euler(R_thorax, R_humerus, "YXY")  # second angle in [0, pi]
    # ISB elevation is a negative rotation about X': take the (a - pi, -b, c - pi) branch.
    plane = yxy[:, 0] - np.pi
    elevation = yxy[:, 1]
    rotation = yxy[:, 2] - np.pi
    return _continuous(plane), elevation, _continuous(rotation)


def _peak_speed(prep, label):
    p = prep.points[label]
    ok = np.all(np.isfinite(p), axis=1)
    if ok.sum() < 3:
        return np.nan, 0
    speed = kinematics.hand_speed(np.where(ok[:, None], p, np.nan), prep.rate_hz)
    k = int(np.nanargmax(speed))
    return float(speed[k]), k


def compute(points, labels, rate_hz, *, units="m", side="auto", markers=None,
            cutoff_hz=DEFAULT_CUTOFF_HZ, max_gap_s=DEFAULT_MAX_GAP_S, gh="auto", t0_s=0.0,
            source=""):
    """Joint angles of one arm from marker trajectories.

    ``points``: T x M x 3 in ``units`` (mm, cm or m); ``labels``: M marker labels; ``rate_hz``:
    marker rate; ``side``: ``auto``, ``R`` or ``L``; ``markers``: None (recognise the set from
    the labels), a dict, or a .json / .toml marker map (:mod:`.markersets`); ``cutoff_hz``: the
    low-pass cut-off (None: no filter); ``gh``: ``offset``, ``score`` or ``auto``
    (:mod:`.frames`). Returns :class:`JointAngles`.
    """
    where = source or "markers"
    labels = [str(lab) for lab in labels]
    set_name, mapping = markersets.resolve(labels, markers, where)
    side = str(side).strip().upper() if side is not None else "AUTO"
    if side not in ("AUTO", "R", "L"):
        raise SynergistError(f"{where}: side {side!r} must be auto, R or L")
    if gh not in ("offset", "score", "auto"):
        raise SynergistError(f"{where}: glenohumeral method {gh!r} must be offset, score or auto")
    avail = [s for s in markersets.SIDES if s in mapping]
    if side != "AUTO" and side not in avail:
        raise SynergistError(f"{where}: no complete {side} arm in the marker set {set_name!r} "
                             f"(arms found: {', '.join(avail) or 'none'})")

    def _prep(labs, quiet=False):
        with warnings.catch_warnings():
            if quiet:
                warnings.simplefilter("ignore", AngleWarning)
            return prepare(points, labels, rate_hz, units=units, wanted=list(dict.fromkeys(labs)),
                           cutoff_hz=cutoff_hz, max_gap_s=max_gap_s, where=where)

    speeds = {}
    if side == "AUTO" or len(avail) > 1:
        for s in avail:
            try:
                speeds[s] = _peak_speed(_prep([mapping[s]["HAND"]], quiet=True), mapping[s]["HAND"])
            except SynergistError:  # an unusable hand marker: that arm cannot be the thrower
                speeds[s] = (np.nan, 0)
    if side == "AUTO":
        side = max(avail, key=lambda s: (np.nan_to_num(speeds[s][0], nan=-1.0)))
        for s, (found, miss) in markersets.incomplete_arms(labels, set_name).items():
            # no silent switch: an arm that lost a marker (a corrupted label) cannot be chosen
            warnings.warn(f"{where}: the {s} arm's markers are incomplete ({', '.join(miss)} missing; "
                          f"{', '.join(found)} found): --side auto took the {side} arm, the only complete one; "
                          f"give --side {s} and a marker map if the {s} arm throws", AngleWarning, stacklevel=2)
    wanted = list(mapping["thorax"].values())
    for lab in mapping[side].values():
        wanted += lab if isinstance(lab, list) else [lab]
    prep = _prep(wanted)
    speeds[side] = _peak_speed(prep, mapping[side]["HAND"])
    arm = mapping[side]
    P = {role: prep.points[lab] for role, lab in mapping["thorax"].items()}
    P.update({role: prep.points[lab] for role, lab in arm.items() if role != "CLUSTER"})
    cluster = [prep.points[lab] for lab in arm.get("CLUSTER", [])]
    other = mapping.get("L" if side == "R" else "R", {}).get("SHO")
    if other is None:  # a set may name the other shoulder without a complete other arm
        cand = markersets.find_label(labels, ("L" if side == "R" else "R") + "SHO")
        other = cand if cand is not None and cand in labels else None
    sho_other = None
    if other is not None:
        try:
            sho_other = _prep([other], quiet=True).points[other]
        except SynergistError:  # unusable: fall back on the one-shoulder width
            sho_other = None
    if side == "L":
        P = {k: fr.mirror(v) for k, v in P.items()}
        cluster = [fr.mirror(c) for c in cluster]
        sho_other = fr.mirror(sho_other) if sho_other is not None else None
    R_t = fr.thorax(P["C7"], P["IJ"], P["PX"], P["T8"])
    GH, width, how = fr.gh_offset(P["SHO"], R_t, P["C7"], P["IJ"], sho_other)
    gh_used, note = "offset", f"acromion offset 0.17 x {width:.3f} m ({how})"
    if gh in ("score", "auto"):
        clus = np.stack(cluster + [P["EL"], P["EM"]], axis=1)
        gh_s, rms, spread = fr.gh_score(R_t, 0.5 * (P["IJ"] + P["C7"]), clus)
        shift = float(np.nanmedian(np.linalg.norm(gh_s - GH, axis=1))) if gh_s is not None else np.inf
        fine = gh_s is not None and rms < fr.SCORE_MAX_RMS_M and spread > 0.05 and shift < fr.SCORE_MAX_SHIFT_M
        if gh == "score" and gh_s is None:
            raise SynergistError(f"{where}: SCoRE needs at least 3 upper-arm markers (CLUSTER + EL, EM) "
                                 "and 20 complete frames")
        if gh == "score" or fine:
            GH, gh_used = gh_s, "score"
            note = f"SCoRE, residual {rms * 1000:.1f} mm, {shift * 1000:.0f} mm from the offset estimate"
        else:
            note += f"; SCoRE not used (residual {rms * 1000:.1f} mm, spread {spread:.2f}, " \
                    f"{shift * 1000:.0f} mm from the offset estimate)"
    R_h = fr.humerus(GH, P["EL"], P["EM"])
    R_f = fr.forearm(P["EL"], P["EM"], P["RS"], P["US"])
    R_hand = fr.hand(P["RS"], P["US"], P["HAND"], P.get("HAND2"))
    plane, elevation, rotation = _shoulder(R_t, R_h)
    elbow = _euler(R_h, R_f, "ZXY")
    wrist = _euler(R_f, R_hand, "ZXY")
    angles = {
        "shoulder_plane": plane, "shoulder_elevation": elevation, "shoulder_rotation": rotation,
        "elbow_flexion": _continuous(elbow[:, 0]), "forearm_pronation": _continuous(elbow[:, 2]),
        "wrist_flexion": _continuous(wrist[:, 0]), "wrist_deviation": wrist[:, 1],
    }
    angles["shoulder_abduction"] = elevation.copy()
    angles["shoulder_horizontal_abduction"] = -plane
    R_h2 = fr.humerus_forearm_plane(GH, P["EL"], P["EM"], P["RS"], P["US"])
    angles["shoulder_external_rotation"] = -_shoulder(R_t, R_h2)[2]
    T = len(plane)
    time_s = float(t0_s) + np.arange(T) / float(rate_hz)
    speed, k = speeds[side]
    events = {}
    notes = {}
    if np.isfinite(speed):
        events["release_s"] = float(time_s[k])
        notes["release_s"] = f"peak speed of {arm['HAND']} ({speed:.1f} m/s)"
    return JointAngles(time_s=time_s, angles=angles, side=side, rate_hz=float(rate_hz),
                       marker_set=set_name, marker_map={g: dict(v) for g, v in mapping.items()
                                                        if g in ("thorax", side)},
                       cutoff_hz=prep.cutoff_hz, gh_method=gh_used, gh_note=note, events=events,
                       event_notes=notes,
                       peak_hand_speed_mps={s: float(v[0]) for s, v in speeds.items() if np.isfinite(v[0])},
                       gaps=[(g.marker, g.start_s + t0_s, g.stop_s + t0_s) for g in prep.gaps if not g.filled],
                       source=source, thorax_origin_m=_unmirror(P["IJ"], side),
                       thorax_axes=_unmirror_axes(R_t, side))


def _unmirror(p, side):
    return fr.mirror(p) if side == "L" else p


def _unmirror_axes(R, side):
    """The thorax frame in the real (unmirrored) lab: mirror the axes back, then flip Z so the
    frame stays right-handed with Z pointing to the subject's right."""
    if side != "L":
        return R
    M = fr.mirror(np.swapaxes(R, 1, 2))  # mirror each axis vector
    out = np.swapaxes(M, 1, 2)
    out[:, :, 2] *= -1.0
    return out


def from_recording(rec, **kw):
    """:func:`compute` on a :class:`analysis.recordings.Recording` (markers in its units)."""
    if rec.points is None or rec.points.size == 0 or not rec.point_rate:
        raise SynergistError(f"{rec.path}: the file holds no marker trajectories")
    try:
        ja = compute(rec.points, rec.point_labels, rec.point_rate, units=rec.point_units or "mm",
                     t0_s=rec.t0_s, source=str(rec.path), **kw)
    except SynergistError as exc:  # every refusal names the file ("glenohumeral centre: ..." alone does not)
        if str(rec.path) in str(exc):
            raise
        raise SynergistError(f"{rec.path}: {exc}") from None
    t_fp, info = foot_plant(rec, before_s=ja.events.get("release_s"))
    if t_fp is not None:
        ja.events["foot_plant_s"] = float(t_fp)
        ja.event_notes["foot_plant_s"] = (f"{info['plate']} reaches the body weight "
                                          f"({info['body_weight_N']:.0f} N, from the plates)")
    else:
        ja.event_notes["foot_plant_s"] = f"not detected: {info}"
    return ja


def from_c3d(path, **kw):
    """:func:`compute` on a C3D file read by :func:`analysis.recordings.load_c3d`."""
    from .. import recordings

    return from_recording(recordings.load_c3d(path), **kw)

