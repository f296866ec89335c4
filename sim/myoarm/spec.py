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
- ``timestep_s``: physics step (s), 2 ms as published.
"""

import warnings
from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from ...errors import SynergistError

SOURCE = "myo-sim myo_sim.build.compose.build_spec('myoarm_r') (Apache-2.0)"

# The seven muscle-driven arm DoF (MoBL-ARMS coordinate names without the side suffix).
DOFS = ("elv_angle", "shoulder_elv", "shoulder_rot", "elbow_flexion", "pro_sup", "flexion", "deviation")
JOINT = {d: d + "_r" for d in DOFS}
GIRDLE_JOINTS = ("sternoclavicular_r2_r", "sternoclavicular_r3_r", "unrotscap_r3_r", "unrotscap_r2_r",
                 "acromioclavicular_r2_r", "acromioclavicular_r3_r", "acromioclavicular_r1_r",
                 "unrothum_r1_r", "unrothum_r3_r", "unrothum_r2_r")
HAND_BODY = "lunate_r"  # the wrist's distal body: joints of bodies below it are finger joints
INTRINSIC_PREFIXES = ("OP", "RI", "LU_RB", "UI_UB")
EXTRINSIC_FINGER_PREFIXES = ("FDS", "FDP", "EDC", "EDM", "EIP", "EPL", "EPB", "FPL", "APL")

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

    def check(self):
        if self.hand_muscles not in ("wrist", "none"):
            raise SynergistError(f"myoarm: hand_muscles = {self.hand_muscles!r} must be 'wrist' or 'none'")
        if self.girdle not in ("coupled", "locked"):
            raise SynergistError(f"myoarm: girdle = {self.girdle!r} must be 'coupled' or 'locked'")
        if not (isinstance(self.timestep_s, (int, float)) and 1e-4 <= self.timestep_s <= 0.01):
            raise SynergistError(f"myoarm: timestep_s = {self.timestep_s!r} must be in [0.0001, 0.01] s")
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
    spec.option.timestep = float(options.timestep_s)
    if options.base:
        _add_base(spec)
    return removed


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


_CACHE = {}


def build(options=None, cache=True):
    """Compiled MyoArm (mujoco.MjModel) for ``options`` (:class:`Options`, default locked
    fingers, no contacts, coupled girdle, moving base, 2 ms). Compiling takes about 1.5 s;
    results are cached per options (``cache=False``: a fresh model). Returns (model, removed)."""
    options = (options or Options()).check()
    key = tuple(sorted(asdict(options).items()))
    if cache and key in _CACHE:
        return _CACHE[key]
    spec = published_spec()
    removed = edit(spec, options)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = _place_base(spec.compile())
    except ValueError as exc:
        raise SynergistError(f"myoarm: the edited model does not compile ({exc})") from None
    if cache:
        _CACHE[key] = (model, removed)
    return model, removed
