"""The plain description of the muscle-driven arm (bpy-free, JSON-serialisable).

Sagittal-plane right arm on a fixed trunk, the convention of ``analysis/demo_data.py``:
x forward, y left, z up; every angle is 0 with the arm hanging straight down and positive
for flexion, which rotates the distal segment forward/up about the lateral (-y) axis.
Three muscle-driven hinges (shoulder, elbow, wrist flexion(+)/extension(-), thesis 4.2),
two antagonist muscles on each, on fixed tendons with constant moment arm ``r_m`` (the
thesis's pulley routing, Eq 4.3-4.7; ``settings.moment_arms = "constant"``) or, with
``"wrapping"`` (:func:`with_moment_arms`), on tendons wrapping a cylinder of radius |r_m| at
the joint, whose moment arm is r_m while wrapped and grows with the angle once the tendon
leaves the cylinder beyond ``settings.unwrap_angle_rad`` (``sim/wrapping.py``). Optional extra hinges ("kinematic_dofs", e.g. shoulder
abduction) follow given trajectories through stiff position servos.

Segment parameters: de Leva (1996), "Adjustments to Zatsiorsky-Seluyanov's segment inertia
parameters", J Biomech 29(9):1223-1230, Table 4 (males; reference stature 1.741 m):
lengths scale with height, masses with body mass, centre of mass and radii of gyration are
fractions of the segment length (hand: wrist joint centre to the 3rd metacarpale).

Muscle parameters: Holzbaur, Murray & Delp (2005), "A model of the upper extremity for
simulating musculoskeletal surgery and analyzing neuromuscular control", Ann Biomed Eng
33(6):829-840, Table 2 (peak isometric force F0, optimal fibre length l_o, tendon slack
length l_t): DELT1 1142.6 N / 0.0976 m, DELT3 259.9 N / 0.1367 m, BIClong 624.3 N /
0.1157 m, TRIlong 798.5 N / 0.1340 m, FCR 74.0 N / 0.0628 m, ECU 93.2 N / 0.0622 m, as the
issue gives them. DELT1's three values (with l_t 0.0930 m) were checked against a public
transcription of the model's muscle file; the publication itself was not at hand to check the
others. The tendon slack lengths (0.0930, 0.0380,
0.2723, 0.1430, 0.2440, 0.2285 m) are given for the record only: the tendon is rigid
(Eq 4.4), so l_t is a constant offset of the musculotendon length and does not change forces.

Moment arms ``r_m`` (sign = action: > 0 shortens the muscle on flexion, Eq 4.3) and rest
angles ``rest_angle_rad`` (q_r, where the muscle length equals its rest length l_mr) are
this model's starting values, of the size of Holzbaur's moment arms and chosen so that the
planted demo synergies give an overhead throw within the joint ranges; Eq 4.8 adapts them.
"""

import copy
import math

from ..errors import SynergistError

MUSCLES = ("m1", "m2", "m3", "m4", "m5", "m6")
MUSCLE_EMG = {"m1": "DeltA", "m2": "DeltP", "m3": "Bic", "m4": "TrpLg", "m5": "WrstF", "m6": "WrstE"}
DOFS = ("shoulder", "elbow", "wrist")

DE_LEVA_STATURE_M = 1.741
# de Leva 1996 Table 4, males: length (m at 1.741 m), mass fraction, CoM fraction from the
# proximal joint, radii of gyration (fractions of length) about the sagittal (x), transverse
# (y, the flexion axis) and longitudinal (z) axes.
DE_LEVA = {
    "upper_arm": {"length_m": 0.2817, "mass": 0.0271, "com": 0.5772, "r_gyr": (0.285, 0.269, 0.158)},
    "forearm": {"length_m": 0.2689, "mass": 0.0162, "com": 0.4574, "r_gyr": (0.276, 0.265, 0.121)},
    "hand": {"length_m": 0.0862, "mass": 0.0061, "com": 0.7900, "r_gyr": (0.628, 0.513, 0.401)},
}
SEGMENTS = ("upper_arm", "forearm", "hand")
SHOULDER_HEIGHT_FRACTION = 0.818  # acromion height / stature (as in analysis/demo_data.py)
SHOULDER_LATERAL_M = -0.18  # right shoulder, m at the default height

# Holzbaur et al. 2005, Table 2: name, F0 (N), l_o (m), tendon slack l_t (m).
HOLZBAUR_2005 = {
    "m1": ("deltoid anterior (DELT1)", 1142.6, 0.0976, 0.0930),
    "m2": ("deltoid posterior (DELT3)", 259.9, 0.1367, 0.0380),
    "m3": ("biceps long head (BIClong)", 624.3, 0.1157, 0.2723),
    "m4": ("triceps long head (TRIlong)", 798.5, 0.1340, 0.1430),
    "m5": ("flexor carpi radialis (FCR)", 74.0, 0.0628, 0.2440),
    "m6": ("extensor carpi ulnaris (ECU)", 93.2, 0.0622, 0.2285),
}
# Starting moment arms (m; sign = action) and the DoF each muscle spans.
MOMENT_ARMS_M = {"m1": 0.050, "m2": -0.025, "m3": 0.035, "m4": -0.025, "m5": 0.015, "m6": -0.012}
MUSCLE_DOF = {"m1": "shoulder", "m2": "shoulder", "m3": "elbow", "m4": "elbow", "m5": "wrist", "m6": "wrist"}

# Joint ranges (rad) and the starting rest angles q_r (rad), initial pose q0 (rad).
DOF_RANGES_RAD = {"shoulder": (math.radians(-60), math.radians(180)),
                  "elbow": (0.0, math.radians(150)),
                  "wrist": (math.radians(-70), math.radians(80))}
REST_ANGLES_RAD = {"shoulder": 1.2, "elbow": 1.4, "wrist": 0.5}
Q0_RAD = {"shoulder": 0.9, "elbow": 1.0, "wrist": -0.3}

# MuJoCo muscle curve shape (the <muscle> defaults): lmin, lmax (l_o units), vmax (l_o/s),
# fpmax, fvmax (F0 units), range (l_o units) used only to map lengths (sim/muscle.py).
MUSCLE_CURVE = {"range": [0.75, 1.05], "lmin": 0.5, "lmax": 1.6, "vmax": 1.5, "fpmax": 1.3, "fvmax": 1.2}
# Activation dynamics (MuJoCo's first-order model, Millard et al. 2013 defaults), s.
TAU_ACT_S = 0.01
TAU_DEACT_S = 0.04


def default_description(height_m=1.769, mass_kg=72.4, segment_lengths_m=None):
    """The default arm for a subject of ``height_m`` (m) and ``mass_kg`` (kg).

    ``segment_lengths_m`` optionally overrides {"upper_arm", "forearm", "hand"} lengths (m)
    (e.g. measured from mocap); masses and inertias still follow de Leva's fractions.
    Returns a plain dict (only lists, floats, strings, bools): see the module docstring.
    """
    for name, value, lo, hi in (("height_m", height_m, 0.5, 2.5), ("mass_kg", mass_kg, 10.0, 300.0)):
        if not isinstance(value, (int, float)) or not math.isfinite(value) or not lo <= value <= hi:
            raise SynergistError(f"arm description: {name} = {value!r} is not in [{lo}, {hi}]")
    lengths = {k: DE_LEVA[k]["length_m"] * height_m / DE_LEVA_STATURE_M for k in SEGMENTS}
    for key, value in (segment_lengths_m or {}).items():
        if key not in lengths:
            raise SynergistError(f"arm description: unknown segment {key!r} (choose from {', '.join(SEGMENTS)})")
        if not isinstance(value, (int, float)) or not math.isfinite(value) or not 0.01 <= value <= 1.0:
            raise SynergistError(f"arm description: segment {key} length {value!r} m is not in [0.01, 1]")
        lengths[key] = float(value)
    segments = []
    for key in SEGMENTS:
        p, L = DE_LEVA[key], lengths[key]
        m = p["mass"] * mass_kg
        segments.append({"name": key, "length_m": L, "mass_kg": m, "com_m": p["com"] * L,
                         "inertia_kg_m2": [m * (g * L) ** 2 for g in p["r_gyr"]]})
    dofs = []
    for dof, seg in zip(DOFS, SEGMENTS):
        dofs.append({"name": dof, "segment": seg, "axis": [0.0, -1.0, 0.0],
                     "range_rad": list(DOF_RANGES_RAD[dof]), "rest_angle_rad": REST_ANGLES_RAD[dof],
                     "q0_rad": Q0_RAD[dof], "damping_Nms_rad": 0.05})
    muscles = []
    for name in MUSCLES:
        source, f0, l_o, l_t = HOLZBAUR_2005[name]
        muscles.append({"name": name, "emg": MUSCLE_EMG[name], "dof": MUSCLE_DOF[name],
                        "source": f"Holzbaur et al. 2005, {source}", "F0_N": f0, "l_o_m": l_o,
                        "l_t_m": l_t, "l_mr_m": l_o, "r_m": MOMENT_ARMS_M[name],
                        "tau_act_s": TAU_ACT_S, "tau_deact_s": TAU_DEACT_S})
    return {
        "subject": {"height_m": float(height_m), "mass_kg": float(mass_kg)},
        "timestep_s": 0.001,
        "gravity_m_s2": [0.0, 0.0, -9.81],
        "shoulder_pos_m": [0.0, SHOULDER_LATERAL_M * height_m / 1.769, SHOULDER_HEIGHT_FRACTION * height_m],
        "segments": segments,
        "dofs": dofs,
        "muscles": muscles,
        "muscle_curve": dict(MUSCLE_CURVE),
        "kinematic_dofs": [],
        "settings": {"joint_limits": False, "moment_arms": "constant", "integrator": "auto"},
    }


def add_kinematic_dof(desc, name, segment="upper_arm", axis=(1.0, 0.0, 0.0), range_rad=(-math.pi, math.pi),
                      kp_Nm_rad=2000.0, kv_Nms_rad=60.0):
    """A copy of ``desc`` with one extra hinge on ``segment`` (placed before its muscle-driven
    hinge, e.g. shoulder abduction about +x), driven towards a given trajectory by a servo of
    stiffness ``kp_Nm_rad`` (N m/rad) on the angle error and ``kv_Nms_rad`` (N m s/rad) on the
    rate error (sim/model.py)."""
    if segment not in SEGMENTS:
        raise SynergistError(f"kinematic DoF {name!r}: unknown segment {segment!r} (choose from {', '.join(SEGMENTS)})")
    taken = set(DOFS) | {k["name"] for k in desc.get("kinematic_dofs", [])}
    if not isinstance(name, str) or not name or name in taken:
        raise SynergistError(f"kinematic DoF name {name!r} is empty or already used")
    if len(axis) != 3 or math.hypot(*axis) < 1e-9:
        raise SynergistError(f"kinematic DoF {name!r}: axis {tuple(axis)!r} is not a 3-vector")
    out = copy.deepcopy(desc)
    out.setdefault("kinematic_dofs", []).append(
        {"name": name, "segment": segment, "axis": [float(a) for a in axis], "range_rad": [float(r) for r in range_rad],
         "kp_Nm_rad": float(kp_Nm_rad), "kv_Nms_rad": float(kv_Nms_rad)})
    return out


def with_moment_arms(desc, mode="wrapping", unwrap_angle_rad=None):
    """A copy of ``desc`` with ``settings.moment_arms = mode`` ("constant" or "wrapping") and,
    if given, ``settings.unwrap_angle_rad`` (rad, the angle q* past which a wrapping tendon
    leaves its cylinder; default ``sim/wrapping.UNWRAP_ANGLE_RAD``)."""
    out = copy.deepcopy(desc)
    out.setdefault("settings", {})["moment_arms"] = mode
    if unwrap_angle_rad is not None:
        out["settings"]["unwrap_angle_rad"] = unwrap_angle_rad
    return validate(out)


def muscle(desc, name):
    """The muscle entry ``name`` (m1..m6) of ``desc``."""
    for m in desc["muscles"]:
        if m["name"] == name:
            return m
    raise SynergistError(f"arm description: no muscle {name!r}")


def dof(desc, name):
    """The DoF entry ``name`` (shoulder, elbow, wrist) of ``desc``."""
    for d in desc["dofs"]:
        if d["name"] == name:
            return d
    raise SynergistError(f"arm description: no DoF {name!r} (choose from {', '.join(DOFS)})")


def muscles_on(desc, dof_name):
    """Names of the muscles spanning ``dof_name``."""
    return [m["name"] for m in desc["muscles"] if m["dof"] == dof_name]


def validate(desc):
    """Raise SynergistError for a description the model cannot be built from."""
    try:
        names = [m["name"] for m in desc["muscles"]]
        dof_names = [d["name"] for d in desc["dofs"]]
    except (KeyError, TypeError) as exc:
        raise SynergistError(f"arm description: missing or malformed entry ({exc})") from None
    if tuple(dof_names) != DOFS:
        raise SynergistError(f"arm description: DoFs {dof_names} must be {list(DOFS)}")
    if tuple(names) != MUSCLES:
        raise SynergistError(f"arm description: muscles {names} must be {list(MUSCLES)}")
    for m in desc["muscles"]:
        for key in ("F0_N", "l_o_m", "l_mr_m", "r_m", "tau_act_s", "tau_deact_s"):
            v = m.get(key)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise SynergistError(f"muscle {m['name']}: {key} = {v!r} is not a finite number")
        for key in ("F0_N", "l_o_m", "l_mr_m", "tau_act_s", "tau_deact_s"):
            if m[key] <= 0:
                raise SynergistError(f"muscle {m['name']}: {key} = {m[key]!r} must be > 0")
        if m["r_m"] == 0:
            raise SynergistError(f"muscle {m['name']}: moment arm r_m is 0")
        if m["dof"] not in DOFS:
            raise SynergistError(f"muscle {m['name']}: unknown DoF {m['dof']!r}")
    for d in desc["dofs"]:
        if not math.isfinite(d.get("rest_angle_rad", float("nan"))):
            raise SynergistError(f"DoF {d['name']}: rest_angle_rad is not a finite number")
    mode = desc.get("settings", {}).get("moment_arms", "constant")
    if mode not in ("constant", "wrapping"):
        raise SynergistError(f"arm description: settings.moment_arms {mode!r} must be 'constant' or 'wrapping'")
    q_star = desc.get("settings", {}).get("unwrap_angle_rad", 1.2)
    if not isinstance(q_star, (int, float)) or not math.isfinite(q_star) or not 0.05 <= q_star <= math.pi - 0.05:
        raise SynergistError(f"arm description: settings.unwrap_angle_rad = {q_star!r} is not in [0.05, pi - 0.05] rad")
    return desc
