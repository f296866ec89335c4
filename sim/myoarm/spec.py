"""Build the MyoArm model through MjSpec: fingers, contacts, shoulder girdle, trunk base.

Source: ``myo_sim.build.compose.build_spec("myoarm_r")`` of the pinned myo-sim package
(MyoSuite's model library, Apache-2.0): the MoBL-ARMS right arm (Holzbaur et al. 2005;
Saul et al. 2015) on a passive, jointless torso scaffold, 38 DoF and 63 muscles. The
muscles keep their published parameters (MuJoCo ``<muscle>`` gain/bias and lengthrange as
myo-sim ships them); only :mod:`.adapt` changes them, on the compiled model.

Edits (all optional, see :class:`Options`):

- ``lock_fingers``: the 20 finger and thumb joints are deleted (the hand becomes one rigid
  body in its published rest pose, fingers extended) and the intrinsic hand muscles (OP, RI,
  LU_RB, UI_UB, whose paths stay inside the now rigid hand) with their tendons go too.
  ``hand_muscles="wrist"`` keeps the extrinsic finger muscles (FDS, FDP, EDC, EDM, EIP,
  EPL, EPB, FPL, APL), which still cross the wrist; ``"none"`` deletes them as well (the
  wrist is then moved by ECRL, ECRB, ECU, FCR, FCU, PL only: fastest).
- ``contacts=False``: contacts disabled (``mjDSBL_CONTACT``); nothing in the arm collides
  with anything the throw needs.
- ``girdle``: ``"coupled"`` (published): the ten clavicle/scapula joints follow
  ``shoulder_elv`` through MoBL-ARMS's equality constraints (the scapulohumeral rhythm:
  kinematic, not muscle-driven); ``"locked"``: those ten joints and their constraints are
  deleted (the scapula stays in its rest pose; faster).
  ``shoulder1_r2`` (= -elv_angle, the YXY humerus sequence) is kept in both cases.
- ``base=True``: the trunk moves. Six joints (three slides along the world axes, then three
  hinges about the body's z, x, y axes: an intrinsic Z-X-Y Euler sequence, yaw first, so the
  gimbal lock lies at 90 deg of trunk flexion) are put on the torso scaffold's root body,
  rotating about ``BASE_POINT`` (the sternal notch, IJ: the sternoclavicular joint centre
  moved onto the midline; set on the compiled model, ``jnt_pos``). Each has a huge armature ``BASE_ARMATURE`` and one general
  actuator ``base_<dof>`` whose force is A (u - w^2 q - 2 w qdot): with the control
  u = qacc* + w^2 q* + 2 w qdot* (computed by :mod:`.base` from the recorded thorax), the
  base's acceleration is qacc* plus a critically damped correction of drift at w =
  ``BASE_OMEGA``. Because A dwarfs the arm's reaction, the base follows the recording
  whatever the arm does, while the arm's equations of motion keep their coupling to the base
  acceleration (the M_arm,base qacc_base and velocity-product terms): gravity and the
  trunk's linear and angular accelerations act on the arm. (A mocap body would teleport the
  arm without giving it the base's acceleration: MuJoCo treats mocap bodies as static.)
- ``kinematic``: arm DoF (names of :data:`DOFS`) that follow the recorded coordinates
  kinematically instead of being muscle-driven (the thesis's protocol, METHOD.md section 6:
  everything kinematically driven except the shoulder, elbow and wrist flexion). Each gets
  the base's construction: armature ``BASE_ARMATURE`` on its joint and a general actuator
  ``kin_<dof>`` of force A (u - w^2 q - 2 w qdot), so with u = qacc* + w^2 q* + 2 w qdot*
  (:func:`.targets.prescribed`) it follows the recording whatever the muscles do, while the
  muscle-driven DoF keep their inertial coupling to it (its acceleration and velocity act on
  them through the mass matrix) and the muscles crossing it still act on them.
- ``timestep_s``: physics step (s), 2 ms as published.
"""

import copy
import warnings
from dataclasses import asdict, dataclass, replace

import mujoco
import numpy as np

from ...errors import SynergistError
from . import build_cache
from .prune import pruned

SOURCE = "myo-sim myo_sim.build.compose.build_spec('myoarm_r') (Apache-2.0)"

# The seven muscle-driven arm DoF (MoBL-ARMS coordinate names without the side suffix).
DOFS = ("elv_angle", "shoulder_elv", "shoulder_rot", "elbow_flexion", "pro_sup", "flexion", "deviation")
JOINT = {d: d + "_r" for d in DOFS}
GIRDLE_JOINTS = ("sternoclavicular_r2_r", "sternoclavicular_r3_r", "unrotscap_r3_r", "unrotscap_r2_r",
                 "acromioclavicular_r2_r", "acromioclavicular_r3_r", "acromioclavicular_r1_r",
                 "unrothum_r1_r", "unrothum_r3_r", "unrothum_r2_r")
HAND_BODY = "lunate_r"  # the wrist's distal body: joints of bodies below it are finger joints
# OpenSim scaffold bodies of the glenohumeral chain (1 g each) ship with a 1 kg m^2 diagonal inertia
# (measured in myo-sim 0.2.3: body_inertia 1 1 1 at body_mass 0.001), which the shoulder coordinates carry: about 2 kg m^2 extra on elv_angle, 1 on
# shoulder_elv, 5-8x the arm's own; a pitch's inverse dynamics then asks 500+ N m rms of the shoulder.
# :func:`edit` sets them to PHANTOM_INERTIA (kg m^2, principal axes). humphant1_r keeps 0.01: it alone
# tells shoulder1_r2 from shoulder_rot (one axis, two joints in a row), and lighter, MuJoCo's soft
# coupling shoulder1_r2 = -elv_angle slips by up to 7 deg (below 1 deg with 0.01; cost: 0.01 kg m^2
# on the shoulder coordinates). (MuJoCo balances a diagonal that breaks the triangle inequality.)
PHANTOM_INERTIA = {"humphant_r": (1e-4, 1e-4, 1e-4), "humphant1_r": (1e-2, 1e-2, 1e-2)}
INTRINSIC_PREFIXES = ("OP", "RI", "LU_RB", "UI_UB")
EXTRINSIC_FINGER_PREFIXES = ("FDS", "FDP", "EDC", "EDM", "EIP", "EPL", "EPB", "FPL", "APL")

# Joint ranges that hold a pitch (deg): MoBL-ARMS's shoulder_rot [-90, 120] cuts about 70 deg of the
# recorded layback (external rotation is negative shoulder_rot here), its elbow stops at 130 deg (pitches
# reach 134-145), and a pitch's wrist passes the published flexion/deviation ranges. ``ranges="pitch"``
# widens those joints to these ranges, MuJoCo's soft joint limits (``solreflimit``/``solimplimit``, as
# published) acting at the widened bounds instead of clipping the targets; the frames of a target outside
# the published range are counted in the reports (``sim.myoarm.targets.coordinates``).
PUBLISHED_RANGES_DEG = {"elv_angle": (-95.0, 130.0), "shoulder_elv": (0.0, 180.0), "shoulder_rot": (-90.0, 120.0),
                        "elbow_flexion": (0.0, 130.0), "pro_sup": (-90.0, 90.0), "flexion": (-45.0, 45.0),
                        "deviation": (-10.0, 25.0)}  # myo-sim 0.2.3 (tests/core/test_myoarm_physics.py)
PITCH_RANGES_DEG = {"shoulder_rot": (-200.0, 130.0), "elbow_flexion": (0.0, 160.0), "flexion": (-80.0, 80.0),
                    "deviation": (-35.0, 40.0), "pro_sup": (-100.0, 100.0)}
# Maximum shortening velocity (optimal fibre lengths per s): MoBL-ARMS (Holzbaur, Murray & Delp 2005,
# Ann Biomed Eng 33:829; Saul et al. 2015) gives every muscle 10 l_o/s; myo-sim 0.2.3 ships 10 on the
# shoulder and elbow muscles and MuJoCo's default 1.5 on the forearm and wrist muscles (a converter default,
# not the source), at which a wrist cannot whip.
VMAX_L0_S = 10.0
# Muscle groups for the bounded athlete-strength factors (F0 x factor, factor in [1, MAX_STRENGTH_FACTOR]);
# the published F0 (Holzbaur 2005: a 50th-percentile adult male) stays beside every factor in the reports.
MUSCLE_GROUPS = {
    "shoulder": ("DELT1", "DELT2", "DELT3", "SUPSP", "INFSP", "SUBSC", "TMIN", "TMAJ", "PECM1", "PECM2",
                 "PECM3", "LAT1", "LAT2", "LAT3", "CORB"),
    "elbow": ("TRIlong", "TRIlat", "TRImed", "ANC", "BIClong", "BICshort", "BRA", "BRD"),
    "forearm": ("SUP", "PT", "PQ"),
    "wrist": ("ECRL", "ECRB", "ECU", "FCR", "FCU", "PL", "FDS", "FDP", "EDC", "EDM", "EIP", "EPL", "EPB",
              "FPL", "APL"),
}
MAX_STRENGTH_FACTOR = 3.0


def muscle_group(name):
    """The MUSCLE_GROUPS group of a muscle (extrinsic finger muscles, e.g. FDS5, are wrist), or None."""
    for g, names in MUSCLE_GROUPS.items():
        if name in names:
            return g
    return "wrist" if name.startswith(EXTRINSIC_FINGER_PREFIXES) else None


BASE_BODY = "Full Body"
from ..base import BASE_ARMATURE, BASE_DOFS, BASE_OMEGA  # noqa: E402,F401  (shared: sim/base.py)
# The model's thorax frame at rest (columns: ISB thorax X anterior, Y superior, Z right, in
# world coordinates) and the sternal notch (IJ), world m, from the compiled published model.
THORAX_AXES0 = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class Options:
    """How :func:`build` edits the published MyoArm (see the module doc)."""

    lock_fingers: bool = True
    hand_muscles: str = "wrist"     # "wrist" (extrinsic finger muscles kept) | "none"
    contacts: bool = False
    girdle: str = "coupled"         # "coupled" (MoBL-ARMS rhythm) | "locked"
    base: bool = True
    timestep_s: float = 0.002
    kinematic: tuple = ()           # arm DoF prescribed from the recording (see the module doc)
    ranges: str = "published"       # "published" | "pitch" (PITCH_RANGES_DEG, soft limits beyond the published)
    vmax: str = "myo-sim"           # "myo-sim": as shipped | "source": VMAX_L0_S for every muscle (MoBL-ARMS)
    strength: tuple = ()            # ((group, factor), ...) F0 factors per MUSCLE_GROUPS group, each in [1, 3]

    def __post_init__(self):
        k = self.kinematic
        if isinstance(k, str):
            k = tuple(filter(None, (s.strip() for s in k.replace("+", ",").split(","))))
        if isinstance(k, (list, set, frozenset)):
            k = tuple(k)
        if isinstance(k, tuple):  # canonical: DOFS order, no repeats (also the build cache's key)
            k = tuple(d for d in DOFS if d in k) + tuple(d for d in dict.fromkeys(k) if d not in DOFS)
        object.__setattr__(self, "kinematic", k)
        st = self.strength
        if isinstance(st, dict):
            st = tuple(sorted(st.items()))
        if isinstance(st, list):
            st = tuple(tuple(x) for x in st)
        object.__setattr__(self, "strength", st)

    def check(self):
        if self.hand_muscles not in ("wrist", "none"):
            raise SynergistError(f"myoarm: hand_muscles = {self.hand_muscles!r} must be 'wrist' or 'none'")
        if self.girdle not in ("coupled", "locked"):
            raise SynergistError(f"myoarm: girdle = {self.girdle!r} must be 'coupled' or 'locked'")
        if not (isinstance(self.timestep_s, (int, float)) and 1e-4 <= self.timestep_s <= 0.01):
            raise SynergistError(f"myoarm: timestep_s = {self.timestep_s!r} must be in [0.0001, 0.01] s")
        if not isinstance(self.kinematic, tuple):
            raise SynergistError(f"myoarm: kinematic = {self.kinematic!r} must be a tuple of DoF names")
        for d in self.kinematic:
            if d not in DOFS:
                raise SynergistError(f"myoarm: kinematic DoF {d!r} is not one of {', '.join(DOFS)}")
        if len(set(self.kinematic)) == len(DOFS):
            raise SynergistError("myoarm: kinematic lists all seven DoF; at least one must be muscle-driven")
        if self.ranges not in ("published", "pitch"):
            raise SynergistError(f"myoarm: ranges = {self.ranges!r} must be 'published' or 'pitch'")
        if self.vmax not in ("source", "myo-sim"):
            raise SynergistError(f"myoarm: vmax = {self.vmax!r} must be 'source' or 'myo-sim'")
        for item in self.strength:
            if not (isinstance(item, tuple) and len(item) == 2 and item[0] in MUSCLE_GROUPS):
                raise SynergistError(f"myoarm: strength entry {item!r} must be (group, factor), group one of "
                                     f"{', '.join(MUSCLE_GROUPS)}")
            f = item[1]
            if not (isinstance(f, (int, float)) and 1.0 <= f <= MAX_STRENGTH_FACTOR):
                raise SynergistError(f"myoarm: strength factor of {item[0]} = {f!r} must be in "
                                     f"[1, {MAX_STRENGTH_FACTOR:g}] (athlete strength, bounded)")
        if self.kinematic and not self.base:
            raise SynergistError("myoarm: kinematic DoF need the moving base (base=True) to be prescribed with it")
        return self


def published_spec():
    """The unedited myo-sim MjSpec of the right arm (a fresh copy each call)."""
    try:
        from myo_sim.build.compose import build_spec
    except ImportError as exc:  # pragma: no cover - the package is pinned in requirements.txt
        raise SynergistError(f"myoarm: the myo-sim package is not installed ({exc})") from None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "Attaching a spec with an empty prefix ..."
        return build_spec("myoarm_r")


def _descendants(spec, name):
    out, todo = set(), [spec.body(name)]
    while todo:
        b = todo.pop()
        for c in b.bodies:
            out.add(c.name)
            todo.append(c)
    return out


def _delete_muscles(spec, prefixes):
    gone = []
    for act in list(spec.actuators):
        if act.name.startswith(prefixes):
            tendon = spec.tendon(act.target)
            spec.delete(act)
            if tendon is not None:
                spec.delete(tendon)
            gone.append(act.name)
    return gone


def edit(spec, options):
    """Apply ``options`` to ``spec`` in place; returns a dict of what was removed."""
    options.check()
    removed = {"joints": [], "muscles": [], "equalities": []}
    if options.lock_fingers:
        fingers = _descendants(spec, HAND_BODY)
        for j in list(spec.joints):
            if j.parent.name in fingers:
                removed["joints"].append(j.name)
                spec.delete(j)
        prefixes = INTRINSIC_PREFIXES + (EXTRINSIC_FINGER_PREFIXES if options.hand_muscles == "none" else ())
        removed["muscles"] += _delete_muscles(spec, prefixes)
    if options.girdle == "locked":
        for e in list(spec.equalities):
            if e.name1 in GIRDLE_JOINTS or e.name2 in GIRDLE_JOINTS:
                removed["equalities"].append(e.name)
                spec.delete(e)
        for name in GIRDLE_JOINTS:
            spec.delete(spec.joint(name))
            removed["joints"].append(name)
    if not options.contacts:
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    for name, inertia in PHANTOM_INERTIA.items():  # the published 1 kg m^2 is an artefact (see there)
        spec.body(name).inertia = list(inertia)
    spec.option.timestep = float(options.timestep_s)
    if options.ranges == "pitch":
        for d, (lo, hi) in PITCH_RANGES_DEG.items():
            j = spec.joint(JOINT[d])  # myo-sim's compiler reads radians
            j.range = np.minimum(np.radians(lo), j.range[0]), np.maximum(np.radians(hi), j.range[1])
    if options.base:
        _add_base(spec)
    _add_kinematic(spec, options.kinematic)
    return removed


def _add_kinematic(spec, dofs):
    """The prescribed arm DoF (``Options.kinematic``): the base's armature and actuator."""
    for d in DOFS:  # always in DOFS order (the prescribed trajectory's column order)
        if d not in dofs:
            continue
        spec.joint(JOINT[d]).armature = BASE_ARMATURE
        act = spec.add_actuator(name=KIN_PREFIX + d, target=JOINT[d], trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        gain, bias = np.zeros(10), np.zeros(10)
        gain[0] = BASE_ARMATURE
        bias[1] = -BASE_ARMATURE * BASE_OMEGA ** 2
        bias[2] = -2.0 * BASE_ARMATURE * BASE_OMEGA
        act.gainprm, act.biasprm = gain, bias
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE


KIN_PREFIX = "kin_"


def kinematic_dofs(model):
    """The arm DoF of a compiled MyoArm that are prescribed (``kin_<dof>`` actuators), in DOFS order."""
    return tuple(d for d in DOFS if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, KIN_PREFIX + d) >= 0)


def base_point(spec_or_model=None):
    """IJ (sternal notch) of the model at rest, world m: the sternoclavicular joint centre
    (the clavicle's origin) moved onto the midline (x = 0)."""
    if isinstance(spec_or_model, mujoco.MjModel):
        m = spec_or_model
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = published_spec().compile()
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    p = d.xpos[m.body("clavicle_r").id].copy()
    p[0] = 0.0
    return p


def _add_base(spec):
    """Base joints and actuators; the hinges' pivot (IJ) is set on the compiled model by
    :func:`_place_base` (the body positions are only known after compiling)."""
    root = spec.body(BASE_BODY)
    if root is None:
        raise SynergistError(f"myoarm: the model has no body {BASE_BODY!r} to carry the trunk")
    from ..base import add_base

    add_base(spec, root)


def _place_base(model):
    """Put the base hinges' pivot at IJ (in the root body's frame, which is world-aligned)."""
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, BASE_DOFS[0])
    if j < 0:
        return model
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    local = base_point(model) - data.xpos[model.body(BASE_BODY).id]
    for name in BASE_DOFS:
        model.jnt_pos[model.joint(name).id] = local
    return model


def _set_muscles(model, options):
    """vmax (``Options.vmax``) and the strength factors (``Options.strength``) on the compiled model:
    gainprm[2] (F0, N) and gainprm[6] (vmax, l_o/s), and the same entries of biasprm (the passive
    force's and the force-velocity's scale; myo-sim ships some with a biasprm F0 unlike the gainprm's)."""
    factors = dict(options.strength)
    for a in range(model.nu):
        if model.actuator_dyntype[a] != mujoco.mjtDyn.mjDYN_MUSCLE:
            continue
        if options.vmax == "source":
            model.actuator_gainprm[a, 6] = model.actuator_biasprm[a, 6] = VMAX_L0_S
        f = factors.get(muscle_group(model.actuator(a).name), 1.0)
        if f != 1.0:
            model.actuator_gainprm[a, 2] *= f  # active and passive force scale together
            model.actuator_biasprm[a, 2] *= f


_CACHE = {}


def build(options=None, cache=True, prune=True):
    """Compiled MyoArm (mujoco.MjModel) for ``options`` (:class:`Options`, default locked
    fingers, no contacts, coupled girdle, moving base, 2 ms). Compiling takes about 2.5-3.5 s;
    results are cached per options, in memory and on disk between sessions (``build_cache``:
    about 10 ms to load; ``cache=False``: a fresh compile). Strength factors only scale F0 on
    the compiled model, so a build with them is a copy of the one without (compiled once,
    cached), rescaled. ``prune``: what no simulation of the build reads is left out
    (``prune.pruned``; False: kept, for the tests that show it changes nothing). Returns (model, removed)."""
    options = (options or Options()).check()
    key = tuple(sorted(asdict(options).items())) + (("prune", bool(prune)),)
    if cache and key in _CACHE:
        return _CACHE[key]
    if options.strength:  # F0 factors change gainprm / biasprm only: a copy of the published-F0 build
        plain, removed = build(replace(options, strength=()), cache=cache, prune=prune)
        model = copy.deepcopy(plain)
        _set_muscles(model, options)
        if cache:
            _CACHE[key] = (model, removed)
        return model, removed
    if cache:
        hit = build_cache.load(key)  # a build compiled in an earlier session (the same model bit for bit)
        if hit is not None:
            _CACHE[key] = hit
            return hit
    spec = published_spec()
    removed = edit(spec, options)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = spec.compile()
        if prune:
            model, removed["unused"] = pruned(spec, model, options.contacts)
        model = _place_base(model)
    except ValueError as exc:
        raise SynergistError(f"myoarm: the edited model does not compile ({exc})") from None
    _set_muscles(model, options)
    if cache:
        _CACHE[key] = (model, removed)
        build_cache.save(key, model, removed)
    return model, removed
