"""The MuJoCo model of the arm described in ``sim/thesis/description.py``, built with ``mujoco.MjSpec``.

The model is built as data, never as text: :func:`build_spec` validates the description
(``description.validate``: every name against ``[A-Za-z0-9_]+``, every number finite and in
range, free text without XML/comment syntax) and fills an ``mujoco.MjSpec`` field by field;
:func:`build_model` compiles it; :func:`to_mjcf` / :func:`export_mjcf` write MJCF with
``MjSpec.to_xml()``. Nothing from the description is ever pasted into XML, and no file is read.

One body per segment (upper arm, forearm, hand) hanging along -z from the fixed shoulder
point; each carries its muscle-driven hinge (axis -y, flexion > 0) and, optionally, extra
kinematic hinges driven by position servos (``kinematic_dofs``). Six fixed tendons of
coefficient -r (constant moment arm r, Eq 4.3; ``settings.moment_arms = "constant"``, the
default) or, with ``"wrapping"``, six spatial tendons wrapping a cylinder of radius |r| at
their joint (posture-dependent moment arms, geometry in ``sim/thesis/wrapping.py``) carry MuJoCo
muscle actuators with explicit force F0 and ``lengthrange`` from
``sim/muscle.lengthrange`` (never the compiler's automatic computation:
``compiler.LRopt.mode = mjLRMODE_NONE``; for wrapping tendons the rest length is measured on
a first compilation). 1 ms step; integrator
``settings.integrator``, "auto": Euler (the cheapest) for the muscle-driven arm, and
``implicitfast`` when servos are present (their stiff damping needs implicit integration); contacts and,
unless ``settings.joint_limits``, the constraint solver are disabled (nothing collides, and
the joint ranges are then documentation checked by the tests, not enforced).

Actuator order: the six muscles m1..m6, then per kinematic DoF a servo pair
``kin_<name>`` (position, control = target angle rad) and ``kinv_<name>`` (velocity,
control = target rate rad/s), in description order, then one per muscle DoF named in
``settings.servo_dofs`` (those DoFs follow a trajectory and their muscles get F0 = 0: the
"other DoFs driven kinematically" of the thesis's per-DoF adaptation, Eq 4.8), then, with a
moving trunk, the six base actuators.

The moving trunk (``settings.base = true``; default false leaves the model exactly as
without it): the shoulder point hangs from a body ``thorax`` placed at the model's sternal
notch IJ (:func:`thorax_point`: ``settings.thorax_pos_m``, default the shoulder point moved
onto the midline, y = 0), carrying the six prescribed base joints of ``sim/base.py`` (slides
along world x, y, z, then intrinsic Z-X-Y hinges pivoting at IJ; huge armature and one
acceleration-feedforward actuator each, first in qpos/qvel). The three hinges stay relative
to the thorax; gravity and the trunk's accelerations act on the arm. The thorax's ISB axes at
rest are :data:`THORAX_AXES0` (X anterior = world x, Y superior = z, Z right = -y); a recorded
thorax becomes the base trajectory through ``sim.base.from_thorax`` /
``sim.base.from_joint_angles`` with :func:`thorax_point` and :data:`THORAX_AXES0`.
"""

from pathlib import Path

import mujoco

from ...errors import SynergistError
from .. import base as B
from . import description as D
from . import muscle as M
from . import wrapping as W


def rest_length(desc, name):
    """Actuator (tendon) length (m) of muscle ``name`` at its DoF's rest angle: -r q_r for the
    fixed tendons; measured on the compiled model for wrapping ones (sim/thesis/wrapping.py)."""
    m = D.muscle(desc, name)
    if wrapping(desc):
        return W.rest_length(build_model(desc), name, D.dof(desc, m["dof"])["rest_angle_rad"])
    return -m["r_m"] * D.dof(desc, m["dof"])["rest_angle_rad"]


def muscle_lengthrange(desc, name):
    """The explicit MuJoCo lengthrange (m) of muscle ``name`` (see sim/thesis/muscle.py)."""
    m = D.muscle(desc, name)
    return M.lengthrange(m["l_o_m"], m["l_mr_m"], rest_length(desc, name), desc["muscle_curve"]["range"])


# The thesis arm's thorax at rest: columns the ISB thorax axes X anterior (+x), Y superior
# (+z), Z right (-y) in world coordinates (x forward, y left, z up).
THORAX_AXES0 = ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0))
THORAX_MASS_KG = 1.0  # the thorax body's own (nominal) mass: carried by the prescribed base, felt by nothing


def has_base(desc):
    """True if ``desc`` asks for the moving trunk (``settings.base``)."""
    return bool(desc.get("settings", {}).get("base", False))


def thorax_point(desc):
    """The model's IJ (sternal notch) at rest, world m: ``settings.thorax_pos_m`` or the
    shoulder point moved onto the midline (y = 0), the base hinges' pivot."""
    p = desc.get("settings", {}).get("thorax_pos_m")
    if p is None:
        s = desc["shoulder_pos_m"]
        p = [s[0], 0.0, s[2]]
    return [float(v) for v in p]


def wrapping(desc):
    """True if ``desc`` asks for wrapping tendons (``settings.moment_arms == "wrapping"``)."""
    return desc.get("settings", {}).get("moment_arms", "constant") == "wrapping"


def _integrator(desc):
    integrator = desc.get("settings", {}).get("integrator", "auto")
    if integrator == "auto":  # servos need their damping integrated implicitly; muscles alone do not
        has_servo = bool(desc.get("kinematic_dofs")) or bool(desc.get("settings", {}).get("servo_dofs"))
        integrator = "implicitfast" if has_servo else "Euler"
    return {"Euler": mujoco.mjtIntegrator.mjINT_EULER, "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
            "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT, "RK4": mujoco.mjtIntegrator.mjINT_RK4}[integrator]


def _comment(desc):
    """The model's header comment (validated text only: no ``--``, ``<`` or ``>`` can occur)."""
    lines = ["Generated by synergist.sim.thesis.model (mujoco.MjSpec) from a plain description (sim/thesis/description.py).",
             "Segments: de Leva 1996 (J Biomech 29:1223), males, scaled to "
             f"{desc['subject']['height_m']:.4g} m, {desc['subject']['mass_kg']:.4g} kg.",
             "Muscles: Holzbaur, Murray, Delp 2005 (Ann Biomed Eng 33:829), Table 2: F0, l_o.",
             ("Spatial tendons wrapping joint cylinders of radius |r| (sim/thesis/wrapping.py)." if wrapping(desc) else
              "Fixed tendons: constant moment arm r (coef = -r, thesis Eq 4.3-4.7)."),
             "lengthrange set explicitly: L_opt = l_o and l_norm(q_r) = l_mr / l_o (sim/thesis/muscle.py)."]
    for m in desc["muscles"]:
        lines.append(f"{m['name']} ({m['emg']}): {m['source']}, F0 {m['F0_N']:.6g} N, l_o {m['l_o_m']:.6g} m; "
                     f"l_mr {m['l_mr_m']:.6g} m, r {m['r_m']:.6g} m")
    return "\n".join(" " + ln for ln in lines) + "\n"


def _add_servo(spec, joint, kp, kv):
    # stiff servo = position actuator (kp, no damping) + velocity actuator (kv) whose controls
    # are the target angle and angular velocity: damping acts on the tracking error only.
    pos = spec.add_actuator(name=f"kin_{joint}", target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    pos.set_to_position(kp=float(kp), kv=0.0)
    vel = spec.add_actuator(name=f"kinv_{joint}", target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    vel.set_to_velocity(kv=float(kv))


def _spec(desc, lengthranges):
    """The ``mujoco.MjSpec`` of a validated ``desc`` with the given {muscle: lengthrange (m)}."""
    wrap = wrapping(desc)
    settings = desc.get("settings", {})
    limits = bool(settings.get("joint_limits", False))
    curve = desc["muscle_curve"]
    kin = desc.get("kinematic_dofs", [])
    servo = list(settings.get("servo_dofs", []))
    spec = mujoco.MjSpec()
    spec.modelname = "synergist_arm"
    spec.comment = _comment(desc)
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.compiler.LRopt.mode = mujoco.mjtLRMode.mjLRMODE_NONE
    spec.option.timestep = float(desc["timestep_s"])
    spec.option.gravity = [float(g) for g in desc["gravity_m_s2"]]
    spec.option.integrator = _integrator(desc)
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    if not limits:
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    parent = spec.worldbody
    pos = [float(p) for p in desc["shoulder_pos_m"]]
    base = has_base(desc)
    if base:  # the shoulder hangs from the moving thorax, pivoting at IJ
        ij = thorax_point(desc)
        thorax = parent.add_body(name="thorax", pos=ij)
        thorax.explicitinertial = True
        thorax.ipos = [0.0, 0.0, 0.0]
        thorax.mass = THORAX_MASS_KG
        thorax.inertia = [0.01, 0.01, 0.01]
        B.add_base(spec, thorax, actuators=False)
        parent, pos = thorax, [p - c for p, c in zip(pos, ij)]
    hinge = mujoco.mjtJoint.mjJNT_HINGE
    for seg, dof in zip(desc["segments"], desc["dofs"]):
        if wrap:  # origin sites of this joint's muscles, in the parent (world for the shoulder)
            W.add_origins(parent, desc, dof["name"], pos)
        body = parent.add_body(name=seg["name"], pos=pos)
        for k in kin:
            if k["segment"] == seg["name"]:
                body.add_joint(name=k["name"], type=hinge, axis=[float(a) for a in k["axis"]],
                               limited=mujoco.mjtLimited.mjLIMITED_FALSE, range=[float(r) for r in k["range_rad"]])
        body.add_joint(name=dof["name"], type=hinge, axis=[float(a) for a in dof["axis"]],
                       limited=mujoco.mjtLimited.mjLIMITED_TRUE if limits else mujoco.mjtLimited.mjLIMITED_FALSE,
                       range=[float(r) for r in dof["range_rad"]], damping=float(dof.get("damping_Nms_rad", 0.0)))
        body.explicitinertial = True
        body.ipos = [0.0, 0.0, -float(seg["com_m"])]
        body.mass = float(seg["mass_kg"])
        body.inertia = [float(i) for i in seg["inertia_kg_m2"]]
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0.0, 0.0, 0.0, 0.0, 0.0, -float(seg["length_m"])],
                      size=[0.025, 0.0, 0.0], contype=0, conaffinity=0, mass=0.0)
        body.add_site(name=f"{seg['name']}_end", pos=[0.0, 0.0, -float(seg["length_m"])])
        if wrap:
            W.add_distal(body, desc, dof)
        parent, pos = body, [0.0, 0.0, -float(seg["length_m"])]
    qpos = [0.0] * len(B.BASE_DOFS) if base else []
    for seg, dof in zip(desc["segments"], desc["dofs"]):
        qpos += [0.0 for k in kin if k["segment"] == seg["name"]] + [float(dof.get("q0_rad", 0.0))]
    spec.add_key(name="q0", qpos=qpos)
    if wrap:
        W.add_tendons(spec, desc)
    else:
        for m in desc["muscles"]:
            spec.add_tendon(name=f"t_{m['name']}").wrap_joint(m["dof"], -float(m["r_m"]))
    for m in desc["muscles"]:
        a = spec.add_actuator(name=m["name"], target=f"t_{m['name']}", trntype=mujoco.mjtTrn.mjTRN_TENDON)
        f0 = 0.0 if m["dof"] in servo else float(m["F0_N"])  # a servo-driven DoF's muscles are switched off
        a.set_to_muscle(timeconst=[float(m["tau_act_s"]), float(m["tau_deact_s"])], tausmooth=0.0,
                        range=[float(r) for r in curve["range"]], force=f0, lmin=float(curve["lmin"]),
                        lmax=float(curve["lmax"]), vmax=float(curve["vmax"]), fpmax=float(curve["fpmax"]),
                        fvmax=float(curve["fvmax"]))
        a.lengthrange = [float(x) for x in lengthranges[m["name"]]]
        a.ctrlrange = [0.0, 1.0]
    for k in kin:
        _add_servo(spec, k["name"], k["kp_Nm_rad"], k["kv_Nms_rad"])
    for name in servo:
        _add_servo(spec, name, *servo_gains(desc, name))
    if base:
        B.add_base_actuators(spec)
    return spec


def build_spec(desc):
    """The ``mujoco.MjSpec`` of the arm described by ``desc`` (validated first).

    Wrapping tendons (sim/thesis/wrapping.py) take two passes: a spec with placeholder lengthranges
    is compiled once to measure the tendon lengths at the rest angles, then the spec is built
    again with the explicit lengthranges computed from them."""
    D.validate(desc)
    if not wrapping(desc):
        return _spec(desc, {m["name"]: muscle_lengthrange(desc, m["name"]) for m in desc["muscles"]})
    W.unwrap_angle(desc)
    first = _compile(_spec(desc, {m["name"]: (0.0, 1.0) for m in desc["muscles"]}))
    return _spec(desc, W.measure_lengthranges(first, desc))


def to_mjcf(desc):
    """The MJCF text (str) of the arm described by ``desc``, written by ``MjSpec.to_xml()``."""
    spec = build_spec(desc)
    _compile(spec)  # to_xml needs a compiled spec
    return spec.to_xml()


SERVO_OMEGA_RAD_S = 300.0  # natural frequency of the servos on muscle DoFs (straight arm)


def servo_gains(desc, dof_name, omega_rad_s=SERVO_OMEGA_RAD_S):
    """(kp N m/rad, kv N m s/rad) of a critically damped position servo on ``dof_name``:
    kp = I w^2, kv = 2 I w with I the inertia (kg m^2) distal to the joint, arm straight."""
    i0 = [d["name"] for d in desc["dofs"]].index(dof_name)
    segs, inertia, dist = desc["segments"][i0:], 0.0, 0.0
    for seg in segs:
        inertia += seg["inertia_kg_m2"][1] + seg["mass_kg"] * (dist + seg["com_m"]) ** 2
        dist += seg["length_m"]
    return inertia * omega_rad_s ** 2, 2.0 * inertia * omega_rad_s


def build_model(desc):
    """Compile ``desc`` into a ``mujoco.MjModel`` (through :func:`build_spec`)."""
    return _compile(build_spec(desc))


def _compile(spec):
    try:
        return spec.compile()
    except ValueError as exc:
        raise SynergistError(f"arm model: MuJoCo cannot compile the description ({' '.join(str(exc).split())})") from None


def export_mjcf(desc, path):
    """Write the MJCF of ``desc`` (``MjSpec.to_xml()``) to ``path`` (loadable by
    ``mujoco.MjModel.from_xml_path``); returns the Path. Nothing is written for a bad description."""
    xml = to_mjcf(desc)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(xml)
    return path


def set_muscle(model, desc_muscle, rest_angle_rad, curve_range=(0.75, 1.05)):
    """Write one muscle's F0 (N), l_mr (m), r (m) and its DoF's q_r (rad) into a compiled
    ``model`` in place (the same numbers :func:`build_spec` would set), without recompiling."""
    name = desc_muscle["name"]
    a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
    t = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, f"t_{name}")
    if a < 0 or t < 0:
        raise SynergistError(f"arm model: no muscle actuator {name!r} on tendon t_{name}")
    r = desc_muscle["r_m"]
    if W.is_wrapping(model, name):  # cylinder radius, sites, measured rest length
        W.set_geometry(model, name, r, rest_angle_rad, desc_muscle["l_o_m"], desc_muscle["l_mr_m"], curve_range)
    else:
        model.wrap_prm[model.tendon_adr[t]] = -r
        model.actuator_lengthrange[a] = M.lengthrange(desc_muscle["l_o_m"], desc_muscle["l_mr_m"],
                                                      -r * rest_angle_rad, curve_range)
    model.actuator_gainprm[a, 2] = desc_muscle["F0_N"]
    model.actuator_biasprm[a, 2] = desc_muscle["F0_N"]


def set_parameters(model, desc, muscles=None):
    """Write the muscle parameters of ``desc`` (all muscles, or the names in ``muscles``)
    into the compiled ``model`` in place."""
    rng = desc["muscle_curve"]["range"]
    for m in desc["muscles"]:
        if muscles is None or m["name"] in muscles:
            set_muscle(model, m, D.dof(desc, m["dof"])["rest_angle_rad"], rng)
    return model
