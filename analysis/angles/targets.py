"""Joint-angle targets for the simulators, from an angles.csv or a C3D (bpy-free).

:func:`load_targets` is the one loader the ``simulate`` / ``adapt`` / ``optimise`` verbs call
for ``--targets FILE``: an ``angles.csv`` (as the ``angles`` verb writes it) or a C3D whose
angles are computed on the fly (:func:`.joint_angles.from_c3d`). Times in s, angles in rad.

:func:`thesis_targets` maps the anatomical angles onto the thesis arm's three hinges
(``sim/thesis/description.py``: shoulder, elbow, wrist flexion; 0 = arm hanging straight down,
positive = the distal segment forward / up):

- shoulder <- ``shoulder_elevation`` (default, ``shoulder="elevation"``): the angle between
  the humerus and the thorax's downward axis, whatever the plane. Chosen because it is defined
  and continuous in every plane (a pitcher's arm works near the frontal plane, where sagittal
  flexion is undefined), and because it is the angle that sets the upper arm's height and so
  the gravity torque the hinge must carry (m g l sin q). It cannot go negative: an arm behind
  the trunk reads as a positive elevation in a backward plane.
  ``shoulder="flexion"``: flexion in the thorax's sagittal plane, atan2(d_x, -d_y) of the
  humerus direction d in thorax axes (forward positive, extension negative); undefined when
  the arm points sideways (the frames where the projection is shorter than sin 20 deg are
  reported).
- elbow <- ``elbow_flexion`` (0 = straight, as the hinge);
- wrist <- ``wrist_flexion`` (palmar flexion positive, as the hinge's flexion).
"""

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import SynergistError
from . import files
from .joint_angles import ISB_DOFS, from_c3d
from .markers import AngleWarning

THESIS_SOURCES = {"shoulder": "shoulder_elevation", "elbow": "elbow_flexion", "wrist": "wrist_flexion"}


@dataclass
class Targets:
    """Target angles: ``angles[dof]`` (rad) on ``time_s`` (s); ``kind`` is "csv" or "c3d"."""

    time_s: np.ndarray
    angles: dict
    source: str
    kind: str
    side: str = None
    rate_hz: float = None
    info: dict = field(default_factory=dict)

    def q(self, dofs=ISB_DOFS):
        """len(dofs) x T (rad); a one-line error names a DoF the file lacks."""
        missing = [d for d in dofs if d not in self.angles]
        if missing:
            raise SynergistError(f"{self.source}: no {missing[0]} angles (it has {', '.join(self.angles)})")
        return np.stack([self.angles[d] for d in dofs])


def load_targets(path, side="auto", markers=None, **kw):
    """:class:`Targets` from an ``angles.csv`` or a ``.c3d`` (other keywords go to
    :func:`.joint_angles.compute`: cutoff_hz, max_gap_s, gh). ``side`` / ``markers`` apply to a
    C3D; for a CSV the side is read from an ``angles.json`` beside it when there is one."""
    p = Path(str(path))
    if not p.is_file():
        raise SynergistError(f"{path}: no such targets file")
    suffix = p.suffix.lower()
    if suffix == ".c3d":
        ja = from_c3d(str(p), side=side, markers=markers, **kw)
        return Targets(time_s=ja.time_s, angles=dict(ja.angles), source=str(p), kind="c3d",
                       side=ja.side, rate_hz=ja.rate_hz,
                       info={"events": dict(ja.events), "marker_set": ja.marker_set,
                             "glenohumeral_centre": ja.gh_method, "cutoff_hz": ja.cutoff_hz})
    if suffix == ".csv":
        t, angles = files.read_csv(str(p))
        rate = float(1.0 / np.median(np.diff(t)))
        info, csv_side = {}, None
        beside = p.with_suffix(".json")
        if beside.is_file():
            from ..bounded_input import MAP_BYTES, load_doc

            try:  # the angles verb's metadata: optional, so an unreadable one is skipped
                meta = load_doc(beside, "angles metadata", max_bytes=MAP_BYTES, fmt="json", strict=False)
            except SynergistError:
                meta = None
            if isinstance(meta, dict):
                csv_side = meta.get("side") if meta.get("side") in ("R", "L") else None
                events = meta.get("events", {})
                info = {"events": events} if isinstance(events, dict) else {}
        want = str(side).upper() if side is not None else "AUTO"
        if want in ("R", "L") and csv_side in ("R", "L") and want != csv_side:
            raise SynergistError(f"{path}: these are {csv_side} arm angles ({beside.name}), not {want}")
        return Targets(time_s=t, angles=angles, source=str(p), kind="csv", side=csv_side,
                       rate_hz=rate, info=info)
    raise SynergistError(f"{path}: targets must be an angles .csv or a .c3d, not {suffix or 'no extension'!r}")


def _fill_nan(x, what):
    x = np.array(x, dtype=float)
    bad = ~np.isfinite(x)
    if bad.all():
        raise SynergistError(f"{what}: no valid samples")
    if bad.any():
        i = np.arange(len(x))
        x[bad] = np.interp(i[bad], i[~bad], x[~bad])
        warnings.warn(f"{what}: {int(bad.sum())} missing samples interpolated", AngleWarning, stacklevel=3)
    return x


def sagittal_flexion(plane_rad, elevation_rad):
    """Shoulder flexion in the thorax's sagittal plane (rad) from ISB plane and elevation;
    returns (flexion, projected length of the unit humerus direction on that plane)."""
    dx = np.sin(elevation_rad) * np.sin(plane_rad)
    dy = -np.cos(elevation_rad)
    return np.arctan2(dx, -dy), np.hypot(dx, dy)


def thesis_targets(angles, shoulder="elevation", desc=None):
    """(q, info): q is 3 x T (rad) for the thesis arm's (shoulder, elbow, wrist) hinges.

    ``angles``: :class:`Targets` or :class:`.joint_angles.JointAngles`; ``shoulder``:
    ``elevation`` or ``flexion`` (module docstring); ``desc``: an arm description whose joint
    ranges are checked (a warning names the DoF and the share of frames outside). NaN samples
    (long marker gaps) are interpolated, with a warning.
    """
    src = getattr(angles, "source", "") or "targets"
    A = angles.angles
    if shoulder not in ("elevation", "flexion"):
        raise SynergistError(f"thesis targets: shoulder angle {shoulder!r} must be 'elevation' or 'flexion'")
    need = ["elbow_flexion", "wrist_flexion"] + (["shoulder_elevation"] if shoulder == "elevation"
                                                  else ["shoulder_plane", "shoulder_elevation"])
    missing = [d for d in need if d not in A]
    if missing:
        raise SynergistError(f"{src}: thesis targets need {missing[0]} (the file has {', '.join(A)})")
    info = {"shoulder": "shoulder_elevation" if shoulder == "elevation" else "sagittal flexion",
            "elbow": "elbow_flexion", "wrist": "wrist_flexion"}
    if shoulder == "elevation":
        qs = _fill_nan(A["shoulder_elevation"], f"{src}: shoulder_elevation")
    else:
        plane = _fill_nan(A["shoulder_plane"], f"{src}: shoulder_plane")
        elev = _fill_nan(A["shoulder_elevation"], f"{src}: shoulder_elevation")
        qs, proj = sagittal_flexion(plane, elev)
        qs = np.unwrap(qs)
        weak = int(np.sum(proj < np.sin(np.radians(20.0))))
        info["frames_ill_defined"] = weak
        if weak:
            warnings.warn(f"{src}: sagittal shoulder flexion ill-defined at {weak} of {len(qs)} frames "
                          "(arm pointing sideways); consider shoulder='elevation'", AngleWarning, stacklevel=2)
    q = np.stack([qs, _fill_nan(A["elbow_flexion"], f"{src}: elbow_flexion"),
                  _fill_nan(A["wrist_flexion"], f"{src}: wrist_flexion")])
    if desc is not None:
        for k, d in enumerate(desc["dofs"]):
            lo, hi = d["range_rad"]
            out = float(np.mean((q[k] < lo) | (q[k] > hi)))
            if out > 0:
                warnings.warn(f"{src}: {d['name']} target outside the arm's range "
                              f"{np.degrees(lo):.0f}..{np.degrees(hi):.0f} deg in {100 * out:.0f} % of frames",
                              AngleWarning, stacklevel=2)
    return q, info
