"""MJCF generation, compilation and export of the arm described in ``sim/description.py``.

One body per segment (upper arm, forearm, hand) hanging along -z from the fixed shoulder
point; each carries its muscle-driven hinge (axis -y, flexion > 0) and, optionally, extra
kinematic hinges driven by position servos (``kinematic_dofs``). Six fixed tendons of
coefficient -r (constant moment arm r, Eq 4.3; ``settings.moment_arms = "constant"``, the
default) or, with ``"wrapping"``, six spatial tendons wrapping a cylinder of radius |r| at
their joint (posture-dependent moment arms, geometry in ``sim/wrapping.py``) carry MuJoCo
``<muscle>`` actuators with explicit force F0 and ``lengthrange`` from
``sim/muscle.lengthrange`` (never the compiler's automatic computation:
``<lengthrange mode="none"/>``; for wrapping tendons the rest length is measured on a first
compilation). 1 ms step; integrator
``settings.integrator``, "auto": Euler (the cheapest) for the muscle-driven arm, and
``implicitfast`` when servos are present (their stiff damping needs implicit integration); contacts and,
unless ``settings.joint_limits``, the constraint solver are disabled (nothing collides, and
the joint ranges are then documentation checked by the tests, not enforced).

Actuator order: the six muscles m1..m6, then per kinematic DoF a servo pair
``kin_<name>`` (position, control = target angle rad) and ``kinv_<name>`` (velocity,
control = target rate rad/s), in description order, then one per muscle DoF named in
``settings.servo_dofs`` (those DoFs follow a trajectory and their muscles get F0 = 0: the
"other DoFs driven kinematically" of the thesis's per-DoF adaptation, Eq 4.8).
"""

from pathlib import Path

import mujoco

from ..errors import SynergistError
from . import description as D
from . import muscle as M
from . import wrapping as W


def _f(x):
    return format(float(x), ".17g")


def _v(xs):
    return " ".join(_f(x) for x in xs)


def rest_length(desc, name):
    """Actuator (tendon) length (m) of muscle ``name`` at its DoF's rest angle: -r q_r for the
    fixed tendons; measured on the compiled model for wrapping ones (sim/wrapping.py)."""
    m = D.muscle(desc, name)
    if wrapping(desc):
        return W.rest_length(build_model(desc), name, D.dof(desc, m["dof"])["rest_angle_rad"])
    return -m["r_m"] * D.dof(desc, m["dof"])["rest_angle_rad"]


def muscle_lengthrange(desc, name):
    """The explicit MuJoCo lengthrange (m) of muscle ``name`` (see sim/muscle.py)."""
    m = D.muscle(desc, name)
    return M.lengthrange(m["l_o_m"], m["l_mr_m"], rest_length(desc, name), desc["muscle_curve"]["range"])


def _servo(joint, kp, kv):
    # stiff servo = position actuator (kp, no damping) + velocity actuator (kv) whose controls
    # are the target angle and angular velocity: damping acts on the tracking error only.
    return [f'    <position name="kin_{joint}" joint="{joint}" kp="{_f(kp)}" kv="0"/>',
            f'    <velocity name="kinv_{joint}" joint="{joint}" kv="{_f(kv)}"/>']


def wrapping(desc):
    """True if ``desc`` asks for wrapping tendons (``settings.moment_arms == "wrapping"``)."""
    return desc.get("settings", {}).get("moment_arms", "constant") == "wrapping"


def to_mjcf(desc):
    """The MJCF text (str) of the arm described by ``desc``.

    Wrapping tendons (sim/wrapping.py) take two passes: the MJCF is compiled once with
    placeholder lengthranges to measure the tendon lengths at the rest angles, then
    regenerated with the explicit lengthranges computed from them."""
    D.validate(desc)
    if not wrapping(desc):
        return _mjcf(desc, {m["name"]: muscle_lengthrange(desc, m["name"]) for m in desc["muscles"]})
    W.unwrap_angle(desc)
    first = _compile(_mjcf(desc, {m["name"]: (0.0, 1.0) for m in desc["muscles"]}))
    return _mjcf(desc, W.measure_lengthranges(first, desc))


def _mjcf(desc, lengthranges):
    wrap = wrapping(desc)
    limits = bool(desc.get("settings", {}).get("joint_limits", False))
    curve = desc["muscle_curve"]
    flags = 'contact="disable"' + ("" if limits else ' constraint="disable"')
    integrator = desc.get("settings", {}).get("integrator", "auto")
    if integrator == "auto":  # servos need their damping integrated implicitly; muscles alone do not
        has_servo = bool(desc.get("kinematic_dofs")) or bool(desc.get("settings", {}).get("servo_dofs"))
        integrator = "implicitfast" if has_servo else "Euler"
    if integrator not in ("Euler", "implicitfast", "implicit", "RK4"):
        raise SynergistError(f"arm description: settings.integrator {integrator!r} is not auto, Euler, "
                             "implicitfast, implicit or RK4")
    kin = desc.get("kinematic_dofs", [])
    servo = list(desc.get("settings", {}).get("servo_dofs", []))
    for name in servo:
        if name not in D.DOFS:
            raise SynergistError(f"arm description: settings.servo_dofs names {name!r}, not one of {', '.join(D.DOFS)}")
    lines = [
        '<mujoco model="synergist_arm">',
        "  <!-- Generated by synergist.sim.model from a plain description (sim/description.py).",
        "       Segments: de Leva 1996 (J Biomech 29:1223), males, scaled to"
        f" {desc['subject']['height_m']:.4g} m, {desc['subject']['mass_kg']:.4g} kg.",
        "       Muscles: Holzbaur, Murray, Delp 2005 (Ann Biomed Eng 33:829), Table 2: F0, l_o.",
        ("       Spatial tendons wrapping joint cylinders of radius |r| (sim/wrapping.py)." if wrap else
         "       Fixed tendons: constant moment arm r (coef = -r, thesis Eq 4.3-4.7)."),
        "       lengthrange set explicitly: L_opt = l_o and l_norm(q_r) = l_mr / l_o (sim/muscle.py). -->",
        '  <compiler angle="radian" autolimits="true">',
        '    <lengthrange mode="none"/>',
        "  </compiler>",
        f'  <option timestep="{_f(desc["timestep_s"])}" gravity="{_v(desc["gravity_m_s2"])}" integrator="{integrator}">',
        f"    <flag {flags}/>",
        "  </option>",
        "  <worldbody>",
    ]
    indent = "    "
    pos = desc["shoulder_pos_m"]
    closers = []
    for i, (seg, dof) in enumerate(zip(desc["segments"], desc["dofs"])):
        if wrap:  # origin sites of this joint's muscles, in the parent (world for the shoulder)
            lines += W.origin_lines(desc, dof["name"], pos, _v, indent)
        lines.append(f'{indent}<body name="{seg["name"]}" pos="{_v(pos)}">')
        for k in kin:
            if k["segment"] == seg["name"]:
                lines.append(f'{indent}  <joint name="{k["name"]}" type="hinge" axis="{_v(k["axis"])}" '
                             f'limited="false" range="{_v(k["range_rad"])}"/>')
        lines.append(f'{indent}  <joint name="{dof["name"]}" type="hinge" axis="{_v(dof["axis"])}" '
                     f'limited="{str(limits).lower()}" range="{_v(dof["range_rad"])}" '
                     f'damping="{_f(dof.get("damping_Nms_rad", 0.0))}"/>')
        lines.append(f'{indent}  <inertial pos="0 0 {_f(-seg["com_m"])}" mass="{_f(seg["mass_kg"])}" '
                     f'diaginertia="{_v(seg["inertia_kg_m2"])}"/>')
        lines.append(f'{indent}  <geom type="capsule" fromto="0 0 0 0 0 {_f(-seg["length_m"])}" size="0.025" '
                     'contype="0" conaffinity="0" mass="0"/>')
        lines.append(f'{indent}  <site name="{seg["name"]}_end" pos="0 0 {_f(-seg["length_m"])}"/>')
        if wrap:
            lines += W.distal_lines(desc, dof, _v, indent + "  ")
        closers.append(f"{indent}</body>")
        pos = [0.0, 0.0, -seg["length_m"]]
        indent += "  "
    lines += reversed(closers)
    lines.append("  </worldbody>")
    qpos = []
    for seg, dof in zip(desc["segments"], desc["dofs"]):
        qpos += [0.0 for k in kin if k["segment"] == seg["name"]] + [dof.get("q0_rad", 0.0)]
    lines += ["  <keyframe>", f'    <key name="q0" qpos="{_v(qpos)}"/>', "  </keyframe>", "  <tendon>"]
    if wrap:
        lines += W.tendon_lines(desc)
    else:
        for m in desc["muscles"]:
            lines.append(f'    <fixed name="t_{m["name"]}"><joint joint="{m["dof"]}" coef="{_f(-m["r_m"])}"/></fixed>')
    lines += ["  </tendon>", "  <actuator>"]
    for m in desc["muscles"]:
        lr = lengthranges[m["name"]]
        lines.append(f'    <!-- {m["name"]} ({m["emg"]}): {m["source"]}, F0 {m["F0_N"]:.6g} N, '
                     f'l_o {m["l_o_m"]:.6g} m; l_mr {m["l_mr_m"]:.6g} m, r {m["r_m"]:.6g} m -->')
        f0 = 0.0 if m["dof"] in servo else m["F0_N"]  # a servo-driven DoF's muscles are switched off
        lines.append(f'    <muscle name="{m["name"]}" tendon="t_{m["name"]}" force="{_f(f0)}" '
                     f'lengthrange="{_v(lr)}" range="{_v(curve["range"])}" lmin="{_f(curve["lmin"])}" '
                     f'lmax="{_f(curve["lmax"])}" vmax="{_f(curve["vmax"])}" fpmax="{_f(curve["fpmax"])}" '
                     f'fvmax="{_f(curve["fvmax"])}" timeconst="{_f(m["tau_act_s"])} {_f(m["tau_deact_s"])}" '
                     'ctrlrange="0 1"/>')
    for k in kin:
        lines += _servo(k["name"], k["kp_Nm_rad"], k["kv_Nms_rad"])
    for name in servo:
        lines += _servo(name, *servo_gains(desc, name))
    lines += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(lines)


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
    """Compile ``desc`` into a ``mujoco.MjModel``."""
    return _compile(to_mjcf(desc))


def _compile(xml):
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise SynergistError(f"arm model: MuJoCo cannot compile the description ({' '.join(str(exc).split())})") from None


def export_mjcf(desc, path):
    """Write the MJCF of ``desc`` to ``path`` (loadable by ``mujoco.MjModel.from_xml_path``); returns the Path."""
    xml = to_mjcf(desc)
    build_model(desc)  # fail before writing a file MuJoCo would reject
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(xml)
    return path


def set_muscle(model, desc_muscle, rest_angle_rad, curve_range=(0.75, 1.05)):
    """Write one muscle's F0 (N), l_mr (m), r (m) and its DoF's q_r (rad) into a compiled
    ``model`` in place (the same numbers ``to_mjcf`` would write), without recompiling."""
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
