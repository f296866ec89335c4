"""Posture-dependent moment arms: muscles as spatial tendons wrapping a cylinder at their joint.

Used when ``settings.moment_arms`` is ``"wrapping"`` (``sim/thesis/model.py``; the default
``"constant"`` keeps the thesis's fixed tendons, Eq 4.3-4.7). Geometry of muscle m on hinge
j, in the plane normal to the hinge axis (the sagittal plane of the default arm); angles psi
are measured at the joint centre from the proximal segment's direction (up) towards the
"front" f = axis x (-z), the side the distal segment moves to in flexion:

* a cylinder ``wrap_<m>`` of radius R = |r_m| on the hinge axis through the joint centre
  (in the distal body; a wrap object only: no mass, no contacts);
* origin site ``<m>_origin`` on the proximal segment and insertion site ``<m>_insertion``
  on the distal segment, both at the distance ``d = R / sin(q*/2)`` from the joint centre,
  q* = ``settings.unwrap_angle_rad`` (default :data:`UNWRAP_ANGLE_RAD` = 1.2 rad, so
  d = 1.77 R: 8.9 cm for the 5 cm deltoid, 2.1 cm for the 1.2 cm wrist extensor). Flexors
  (r > 0) attach on the segment axes; extensors (r < 0) beta = max(0, (q_hi + 0.1 - pi/2)/2)
  off the axes towards the back (q_hi: the DoF's upper range end; beta = 0.84, 0.57, 0 rad
  for shoulder, elbow, wrist), which moves their wrapped range up (below). All distances
  scale with R, so the moment arm below is proportional to r everywhere;
* a side site ``<m>_side`` (distal body, at d on +f for a flexor, -f for an extensor): the
  tendon wraps on the muscle's side.

Tendon length (m) with q the joint angle (rad, 0 = straight): wrapped, a flexor
L = 2 sqrt(d^2 - R^2) + R (pi - q - 2 acos(R/d)); straight, L = 2 d cos(q/2). The moment arm
rho = -dL/dq (m, sign = action as r_m; :func:`moment_arm`) is

* flexor: rho = r for q <= q*, then d sin(q/2) (1.19 r at 1.48 rad, 1.49 r at 2 rad);
* extensor, u = q - 2 beta: rho = r for u >= -q*, then -d sin(|u|/2); i.e. the shoulder
  extensor is r above 0.47 rad, the elbow's above -0.05 rad (its whole range), the wrist's
  above -1.2 rad;

continuous at the unwrap angle (the straight line just touches the cylinder). In the demo
throw (shoulder 0.77-1.48, elbow 0.65-1.51 rad) the shoulder and elbow flexors leave their
cylinders above 1.2 rad (moment arm up to +19 %); all other muscles stay wrapped.

Limitation (measured with MuJoCo 4.0.1, tests/core/test_moment_arms.py): far into the
antagonist's direction MuJoCo's wrap jumps to the other side of the cylinder (the length
jumps, the moment arm changes sign): flexors below -pi/2 (outside every joint range),
extensors above about pi/2 + beta: the shoulder extensor above 2.42 rad and the elbow
extensor above 2.14 rad, inside those joints' documented ranges (3.14, 2.62 rad), so poses
beyond those angles are not modelled; the wrist extensor's jump (1.57 rad) lies beyond the
wrist's range. With kinematic DoFs, rest lengths are measured with them at 0.

Lengthrange: the rest length L(q_r) is measured on the compiled model (``mj_fwdPosition``
with the DoF at q_r, every other joint at qpos0, ``ten_length``) and ``sim/muscle.lengthrange``
inverts MuJoCo's length mapping with it, exactly as for the fixed tendons: two passes, the
model's MjSpec is compiled once with placeholder lengthranges to measure, then given the
numbers and compiled again (so an exported MJCF carries them). :func:`add_origins`, :func:`add_distal` and
:func:`add_tendons` add the geometry to the model's ``mujoco.MjSpec`` (``sim/thesis/model.py``);
:func:`set_geometry` patches a compiled model.
"""

import math

import mujoco
import numpy as np

from ...errors import SynergistError
from . import description as D
from . import muscle as M

UNWRAP_ANGLE_RAD = 1.2  # q*: the flexor unwraps above +q*, the extensor below -q* (rad)
WRAP_MARGIN_RAD = 0.1  # the extensors' wrap holds this far past the DoF's upper range end (rad)
CYLINDER_HALF_HEIGHT_M = 0.03  # drawn size only: MuJoCo wraps on the infinite cylinder


def unwrap_angle(desc):
    """q* (rad) of ``desc``: ``settings.unwrap_angle_rad``, default :data:`UNWRAP_ANGLE_RAD`."""
    q = desc.get("settings", {}).get("unwrap_angle_rad", UNWRAP_ANGLE_RAD)
    if not isinstance(q, (int, float)) or not math.isfinite(q) or not 0.05 <= q <= math.pi - 0.05:
        raise SynergistError(f"arm description: settings.unwrap_angle_rad = {q!r} is not in [0.05, pi - 0.05] rad")
    return float(q)


def attach_distance(r_m, unwrap_angle_rad):
    """Distance d (m) of origin and insertion from the joint centre: |r| / sin(q*/2)."""
    return abs(r_m) / math.sin(0.5 * unwrap_angle_rad)


def moment_arm(q_rad, r_m, unwrap_angle_rad, offset_rad=0.0):
    """The documented moment arm rho(q) (m, sign = action) of a wrapping muscle of moment arm
    ``r_m`` (m) with attachments ``offset_rad`` (beta, :func:`offset_angle`) off the axis."""
    q = np.asarray(q_rad, dtype=float)
    d = attach_distance(r_m, unwrap_angle_rad)
    if r_m > 0:  # flexor
        return np.where(q > unwrap_angle_rad, d * np.sin(np.abs(q) / 2), r_m)
    u = q - 2.0 * offset_rad
    return np.where(u < -unwrap_angle_rad, -d * np.sin(np.abs(u) / 2), r_m)


def front(axis):
    """Unit direction (3,) the distal segment (along -z) moves to for a positive rotation about ``axis``."""
    a = np.asarray(axis, dtype=float)
    f = np.cross(a / np.linalg.norm(a), [0.0, 0.0, -1.0])
    n = np.linalg.norm(f)
    if n < 1e-6:
        raise SynergistError(f"arm description: hinge axis {list(axis)} is along the segment; wrapping needs it across")
    return f / n


def offset_angle(desc, name):
    """beta (rad): how far the attachments of muscle ``name`` sit off the segment axis, towards
    its side. 0 for flexors; for extensors max(0, (q_hi + MARGIN - pi/2) / 2), q_hi the upper
    end of the DoF's range, so that the wrap holds up to q_hi + MARGIN (module doc)."""
    m = D.muscle(desc, name)
    if m["r_m"] > 0:
        return 0.0
    q_hi = float(D.dof(desc, m["dof"])["range_rad"][1])
    return max(0.0, 0.5 * (q_hi + WRAP_MARGIN_RAD - 0.5 * math.pi))


def _attachments(desc, name, axis):
    """(origin offset from the joint centre in the proximal frame, insertion and side site in
    the distal frame), m, for muscle ``name`` at the straight pose."""
    m = D.muscle(desc, name)
    d, beta = attach_distance(m["r_m"], unwrap_angle(desc)), offset_angle(desc, name)
    f, z = front(axis), np.array([0.0, 0.0, 1.0])
    s = 1.0 if m["r_m"] > 0 else -1.0  # the muscle's side: +f flexor, -f extensor
    origin = d * (math.cos(beta) * z + s * math.sin(beta) * f)
    insertion = d * (-math.cos(beta) * z + s * math.sin(beta) * f)
    return origin + 0.0, insertion + 0.0, s * d * f + 0.0  # + 0.0: no "-0" in the exported MJCF


def add_distal(spec_body, desc, dof_entry):
    """Add the cylinders ``wrap_<m>``, insertion and side sites of ``dof_entry``'s muscles to
    the distal body ``spec_body`` (an ``mujoco.MjsBody`` of the model's MjSpec)."""
    for name in D.muscles_on(desc, dof_entry["name"]):
        _, insertion, side = _attachments(desc, name, dof_entry["axis"])
        g = spec_body.add_geom(name=f"wrap_{name}", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                               size=[abs(D.muscle(desc, name)["r_m"]), CYLINDER_HALF_HEIGHT_M, 0.0],
                               contype=0, conaffinity=0, mass=0.0, group=3)
        g.alt.type = mujoco.mjtOrientation.mjORIENTATION_ZAXIS
        g.alt.zaxis = [float(a) for a in dof_entry["axis"]]
        spec_body.add_site(name=f"{name}_insertion", pos=insertion.tolist())
        spec_body.add_site(name=f"{name}_side", pos=side.tolist())


def add_origins(spec_body, desc, dof_name, joint_pos):
    """Add the origin sites of ``dof_name``'s muscles to the proximal body ``spec_body``, for
    the joint centre at ``joint_pos`` (3,) m in that body's frame."""
    for name in D.muscles_on(desc, dof_name):
        origin, _, _ = _attachments(desc, name, D.dof(desc, dof_name)["axis"])
        spec_body.add_site(name=f"{name}_origin", pos=(np.asarray(joint_pos, dtype=float) + origin).tolist())


def add_tendons(spec, desc):
    """Add the spatial tendons t_<m>: origin site, cylinder (with its side site), insertion."""
    for m in desc["muscles"]:
        t = spec.add_tendon(name=f"t_{m['name']}")
        t.wrap_site(f"{m['name']}_origin")
        t.wrap_geom(f"wrap_{m['name']}", f"{m['name']}_side")
        t.wrap_site(f"{m['name']}_insertion")


def _ids(model, name):
    t = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, f"t_{name}")
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"wrap_{name}")
    s = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{name}_{k}") for k in ("origin", "insertion", "side")]
    if min([t, g] + s) < 0:
        raise SynergistError(f"arm model: muscle {name!r} has no wrapping tendon t_{name} (cylinder, sites)")
    return t, g, s


def _dof_qadr(model, site_id):
    """qpos address of the muscle-driven hinge (shoulder/elbow/wrist) of the insertion site's body."""
    b = model.site_bodyid[site_id]
    for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
        if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) in D.DOFS:
            return int(model.jnt_qposadr[j])
    raise SynergistError(f"arm model: no muscle-driven hinge on the body of site {site_id}")


def is_wrapping(model, name):
    """True if muscle ``name``'s tendon in ``model`` is a spatial (wrapping) tendon."""
    t = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, f"t_{name}")
    return t >= 0 and model.wrap_type[model.tendon_adr[t]] != mujoco.mjtWrap.mjWRAP_JOINT


def rest_length(model, name, rest_angle_rad, data=None):
    """Tendon length (m) of muscle ``name`` in the compiled ``model`` with its DoF at
    ``rest_angle_rad`` (rad) and every other joint at qpos0 (mj_fwdPosition, ten_length)."""
    t, _, s = _ids(model, name)
    data = mujoco.MjData(model) if data is None else data
    data.qpos[:] = model.qpos0
    data.qpos[_dof_qadr(model, s[1])] = rest_angle_rad
    mujoco.mj_fwdPosition(model, data)
    return float(data.ten_length[t])


def measure_lengthranges(model, desc):
    """{muscle: explicit lengthrange (m)} of the wrapping muscles of ``desc`` from ``model``
    (its first-pass compilation): L(q_r) measured, then ``muscle.lengthrange``."""
    data, rng, out = mujoco.MjData(model), desc["muscle_curve"]["range"], {}
    for m in desc["muscles"]:
        L_rest = rest_length(model, m["name"], D.dof(desc, m["dof"])["rest_angle_rad"], data)
        out[m["name"]] = M.lengthrange(m["l_o_m"], m["l_mr_m"], L_rest, rng)
    return out


def set_geometry(model, name, r_m, rest_angle_rad, l_o_m, l_mr_m, curve_range):
    """Write moment arm ``r_m`` (m: cylinder radius, attachment distances scaled with it)
    and the lengthrange for (l_o, l_mr, q_r) into the compiled wrapping ``model``, in place."""
    t, g, (so, si, ss) = _ids(model, name)
    a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
    R_old = float(model.geom_size[g, 0])
    if not (isinstance(r_m, (int, float, np.floating)) and math.isfinite(r_m) and r_m != 0):
        raise SynergistError(f"arm model: muscle {name} moment arm r {r_m!r} m is not a finite non-zero number")
    k = abs(r_m) / R_old  # the geometry scales with R (d / R is fixed by q*)
    side_is_front = _side_is_front(model, name)
    if (r_m > 0) != side_is_front:
        raise SynergistError(f"arm model: muscle {name} r {r_m!r} m would change its action (flexor/extensor); "
                             "rebuild the model")
    joint = model.body_pos[model.site_bodyid[si]]  # joint centre in the proximal frame
    model.geom_size[g, 0] = abs(r_m)
    model.site_pos[si] *= k
    model.site_pos[ss] *= k
    model.site_pos[so] = joint + k * (model.site_pos[so] - joint)
    L_rest = rest_length(model, name, rest_angle_rad)
    model.actuator_lengthrange[a] = M.lengthrange(l_o_m, l_mr_m, L_rest, curve_range)


def _side_is_front(model, name):
    """True if muscle ``name``'s side site is on the flexion side (a flexor)."""
    _, _, (_, si, ss) = _ids(model, name)
    b = model.site_bodyid[si]
    for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
        if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) in D.DOFS:
            return float(np.dot(model.site_pos[ss], front(model.jnt_axis[j]))) > 0
    raise SynergistError(f"arm model: no muscle-driven hinge for muscle {name}")
