"""The plain description of the muscle-driven arm (bpy-free, JSON-serialisable).

Sagittal-plane right arm on a fixed trunk, the convention of ``analysis/demo_data.py``:
x forward, y left, z up; every angle is 0 with the arm hanging straight down and positive
for flexion, which rotates the distal segment forward/up about the lateral (-y) axis.
Three muscle-driven hinges (shoulder, elbow, wrist flexion(+)/extension(-), thesis 4.2),
two antagonist muscles on each, on fixed tendons with constant moment arm ``r_m`` (the
thesis's pulley routing, Eq 4.3-4.7; ``settings.moment_arms = "constant"``) or, with
``"wrapping"`` (:func:`with_moment_arms`), on tendons wrapping a cylinder of radius |r_m| at
the joint, whose moment arm is r_m while wrapped and grows with the angle once the tendon
leaves the cylinder beyond ``settings.unwrap_angle_rad`` (``sim/thesis/wrapping.py``). Optional extra hinges ("kinematic_dofs", e.g. shoulder
abduction) follow given trajectories through stiff position servos. ``settings.base``
(default false: the fixed trunk of the thesis) hangs the shoulder from a moving thorax whose
pose follows a recorded trunk (``sim/thesis/model.py``, ``sim/base.py``; ``settings.thorax_pos_m``
the sternal notch IJ at rest, m, default the shoulder point moved onto the midline);
:func:`with_base` makes such a copy.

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
import re

from ...errors import SynergistError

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
# fpmax, fvmax (F0 units), range (l_o units) used only to map lengths (sim/thesis/muscle.py).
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
    rate error (sim/thesis/model.py)."""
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


def with_base(desc, base=True, thorax_pos_m=None):
    """A copy of ``desc`` with ``settings.base = base`` (the moving trunk) and, if given,
    ``settings.thorax_pos_m`` (3,) m, the sternal notch IJ at rest (the base hinges' pivot)."""
    out = copy.deepcopy(desc)
    out.setdefault("settings", {})["base"] = base
    if thorax_pos_m is not None:
        out["settings"]["thorax_pos_m"] = [float(v) for v in thorax_pos_m] \
            if isinstance(thorax_pos_m, (list, tuple)) else thorax_pos_m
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


NAME_RE = re.compile(r"[A-Za-z0-9_]+")
# Free text (a muscle's source): letters, digits, spaces and a few signs; never "--", "<", ">",
# "&" or quotes, so that it cannot close or open anything in an exported MJCF comment.
TEXT_RE = re.compile(r"[A-Za-z0-9 _.,;:()/+'-]*")
TEXT_MAX = 200
INTEGRATORS = ("auto", "Euler", "implicitfast", "implicit", "RK4")


def _fail(field, value, what):
    shown = repr(value)
    shown = shown if len(shown) <= 60 else shown[:57] + "..."
    raise SynergistError(f"arm description: {field} = {shown} {what}")


def _tables(items, field):
    """(``field[i]``, item, its checked name) for each entry of a list that must hold tables."""
    for i, item in enumerate(items):
        f = f"{field}[{i}]"
        if not isinstance(item, dict):
            _fail(f, item, "is not a table")
        yield f, item, _name(item.get("name"), f"{f}.name")


def _entry(parent, key, field, kind=dict):
    if not isinstance(parent, dict) or key not in parent:
        raise SynergistError(f"arm description: {field} is missing")
    value = parent[key]
    if not isinstance(value, kind):
        _fail(field, value, f"is not a {'table' if kind is dict else 'list'}")
    return value


def _name(value, field):
    if not isinstance(value, str) or not NAME_RE.fullmatch(value) or len(value) > 64:
        _fail(field, value, "is not a name of 1-64 letters, digits or underscores ([A-Za-z0-9_]+)")
    return value


def _text(value, field):
    if not isinstance(value, str) or len(value) > TEXT_MAX or not TEXT_RE.fullmatch(value) or "--" in value:
        _fail(field, value, f"is not plain text (at most {TEXT_MAX} letters, digits, spaces and .,;:()/+'-; "
                            "no '--')")
    return value


def _num(value, field, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False, unit=""):
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        ok = (value > lo if lo_open else value >= lo) and (value < hi if hi_open else value <= hi)
    if not ok:
        span = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        _fail(field, value, f"is not a finite number in {span}{' ' + unit if unit else ''}")
    return float(value)


def _vec(value, field, n, lo=-math.inf, hi=math.inf, unit=""):
    if not isinstance(value, (list, tuple)) or len(value) != n:
        _fail(field, value, f"is not a list of {n} numbers")
    return [_num(v, f"{field}[{i}]", lo, hi, unit=unit) for i, v in enumerate(value)]


def _axis(value, field):
    v = _vec(value, field, 3, -1e3, 1e3)
    if math.hypot(*v) < 1e-9:
        _fail(field, value, "is not a non-zero 3-vector")


def _range(value, field, lo, hi, unit="rad"):
    r = _vec(value, field, 2, lo, hi, unit)
    if not r[0] < r[1]:
        _fail(field, value, "is not an increasing pair")
    return r


def validate(desc):
    """Check a description the model is built from; returns it unchanged.

    Every name (segments, DoFs, muscles, their EMG labels, kinematic DoFs) must match
    ``[A-Za-z0-9_]+``, free text (a muscle's ``source``) is plain text (:data:`TEXT_RE`, no
    ``--``), and every number is finite and within a physical range (``F0_N`` in (0, 1e5] N,
    lengths in (0, 5] m, moment arms non-zero within 1 m, angles within 2 pi rad, time
    constants in (0, 1] s, ...). Raises a one-line SynergistError naming the field, e.g.
    ``arm description: muscles[2].source = '...' is not plain text ...``. Description data are
    never pasted into XML (``sim/thesis/model.py`` builds an MjSpec), so this is the data's check, not
    an escape mechanism.
    """
    if not isinstance(desc, dict):
        _fail("description", desc, "is not a table")
    subject = _entry(desc, "subject", "subject")
    _num(subject.get("height_m"), "subject.height_m", 0.5, 2.5, unit="m")
    _num(subject.get("mass_kg"), "subject.mass_kg", 10.0, 300.0, unit="kg")
    _num(desc.get("timestep_s"), "timestep_s", 0.0, 0.01, lo_open=True, unit="s")
    _vec(desc.get("gravity_m_s2"), "gravity_m_s2", 3, -100.0, 100.0, "m/s^2")
    _vec(desc.get("shoulder_pos_m"), "shoulder_pos_m", 3, -10.0, 10.0, "m")
    segments = _entry(desc, "segments", "segments", list)
    dofs = _entry(desc, "dofs", "dofs", list)
    muscles = _entry(desc, "muscles", "muscles", list)
    seg_names = []
    for f, seg, name in _tables(segments, "segments"):
        seg_names.append(name)
        length = _num(seg.get("length_m"), f"{f}.length_m", 0.0, 5.0, lo_open=True, unit="m")
        _num(seg.get("mass_kg"), f"{f}.mass_kg", 0.0, 500.0, lo_open=True, unit="kg")
        _num(seg.get("com_m"), f"{f}.com_m", 0.0, length, unit="m")
        for k, v in enumerate(_vec(seg.get("inertia_kg_m2"), f"{f}.inertia_kg_m2", 3, 0.0, 100.0, "kg m^2")):
            if not v > 0:
                _fail(f"{f}.inertia_kg_m2[{k}]", v, "must be > 0 kg m^2")
    if len(segments) != len(DOFS) or len(set(seg_names)) != len(seg_names):
        _fail("segments", seg_names, f"must be {len(DOFS)} segments with distinct names")
    dof_names = []
    for i, (f, d, name) in enumerate(_tables(dofs, "dofs")):
        dof_names.append(name)
        if i < len(seg_names) and d.get("segment", seg_names[i]) != seg_names[i]:
            _fail(f"{f}.segment", d.get("segment"), f"must be {seg_names[i]} (the DoFs follow the segments)")
        _axis(d.get("axis"), f"{f}.axis")
        _range(d.get("range_rad"), f"{f}.range_rad", -2 * math.pi, 2 * math.pi)
        _num(d.get("rest_angle_rad"), f"{f}.rest_angle_rad", -2 * math.pi, 2 * math.pi, unit="rad")
        _num(d.get("q0_rad", 0.0), f"{f}.q0_rad", -2 * math.pi, 2 * math.pi, unit="rad")
        _num(d.get("damping_Nms_rad", 0.0), f"{f}.damping_Nms_rad", 0.0, 1e4, unit="N m s/rad")
    if tuple(dof_names) != DOFS:
        raise SynergistError(f"arm description: DoFs {dof_names} must be {list(DOFS)}")
    names = [name for _, _, name in _tables(muscles, "muscles")]
    if tuple(names) != MUSCLES:
        raise SynergistError(f"arm description: muscles {names} must be {list(MUSCLES)}")
    for i, m in enumerate(muscles):
        f = f"muscles[{i}] ({m['name']})"
        _name(m.get("emg", m["name"]), f"{f}.emg")
        _text(m.get("source", ""), f"{f}.source")
        if m.get("dof") not in DOFS:
            _fail(f"{f}.dof", m.get("dof"), f"is not one of {', '.join(DOFS)}")
        _num(m.get("F0_N"), f"{f}.F0_N", 0.0, 1e5, lo_open=True, unit="N")
        _num(m.get("l_o_m"), f"{f}.l_o_m", 0.0, 5.0, lo_open=True, unit="m")
        _num(m.get("l_mr_m"), f"{f}.l_mr_m", 0.0, 5.0, lo_open=True, unit="m")
        if "l_t_m" in m:
            _num(m["l_t_m"], f"{f}.l_t_m", 0.0, 5.0, unit="m")
        r = _num(m.get("r_m"), f"{f}.r_m", -1.0, 1.0, unit="m")
        if r == 0:
            _fail(f"{f}.r_m", r, "must be non-zero (moment arm r_m is 0)")
        _num(m.get("tau_act_s"), f"{f}.tau_act_s", 0.0, 1.0, lo_open=True, unit="s")
        _num(m.get("tau_deact_s"), f"{f}.tau_deact_s", 0.0, 1.0, lo_open=True, unit="s")
    curve = _entry(desc, "muscle_curve", "muscle_curve")
    _range(curve.get("range"), "muscle_curve.range", 0.01, 10.0, unit="l_o")
    _num(curve.get("lmin"), "muscle_curve.lmin", 0.0, 1.0, lo_open=True, hi_open=True)
    _num(curve.get("lmax"), "muscle_curve.lmax", 1.0, 10.0, lo_open=True)
    _num(curve.get("vmax"), "muscle_curve.vmax", 0.0, 100.0, lo_open=True, unit="l_o/s")
    _num(curve.get("fpmax"), "muscle_curve.fpmax", 0.0, 100.0)
    _num(curve.get("fvmax"), "muscle_curve.fvmax", 1.0, 100.0, lo_open=True)
    kin = desc.get("kinematic_dofs", [])
    if not isinstance(kin, list):
        _fail("kinematic_dofs", kin, "is not a list")
    taken = set(DOFS)
    for i, k in enumerate(kin):
        f = f"kinematic_dofs[{i}]"
        if not isinstance(k, dict):
            _fail(f, k, "is not a table")
        name = _name(k.get("name"), f"{f}.name")
        if name in taken:
            _fail(f"{f}.name", name, "is already used")
        taken.add(name)
        if k.get("segment") not in seg_names:
            _fail(f"{f}.segment", k.get("segment"), f"is not one of {', '.join(seg_names)}")
        _axis(k.get("axis"), f"{f}.axis")
        _range(k.get("range_rad"), f"{f}.range_rad", -2 * math.pi, 2 * math.pi)
        _num(k.get("kp_Nm_rad"), f"{f}.kp_Nm_rad", 0.0, 1e7, unit="N m/rad")
        _num(k.get("kv_Nms_rad"), f"{f}.kv_Nms_rad", 0.0, 1e6, unit="N m s/rad")
    settings = desc.get("settings", {})
    if not isinstance(settings, dict):
        _fail("settings", settings, "is not a table")
    if not isinstance(settings.get("joint_limits", False), bool):
        _fail("settings.joint_limits", settings.get("joint_limits"), "is not true or false")
    if not isinstance(settings.get("base", False), bool):
        _fail("settings.base", settings.get("base"), "is not true or false (the moving trunk)")
    if settings.get("thorax_pos_m") is not None:
        _vec(settings["thorax_pos_m"], "settings.thorax_pos_m", 3, -10.0, 10.0, "m")
    mode = settings.get("moment_arms", "constant")
    if mode not in ("constant", "wrapping"):
        raise SynergistError(f"arm description: settings.moment_arms {mode!r} must be 'constant' or 'wrapping'")
    if settings.get("integrator", "auto") not in INTEGRATORS:
        raise SynergistError(f"arm description: settings.integrator {settings.get('integrator')!r} is not "
                             "auto, Euler, implicitfast, implicit or RK4")
    servo = settings.get("servo_dofs", [])
    if not isinstance(servo, (list, tuple)) or any(n not in DOFS for n in servo):
        raise SynergistError(f"arm description: settings.servo_dofs {servo!r} must list names of {', '.join(DOFS)}")
    q_star = settings.get("unwrap_angle_rad", 1.2)
    if not isinstance(q_star, (int, float)) or isinstance(q_star, bool) or not math.isfinite(q_star) \
            or not 0.05 <= q_star <= math.pi - 0.05:
        raise SynergistError(f"arm description: settings.unwrap_angle_rad = {q_star!r} is not in [0.05, pi - 0.05] rad")
    return desc
