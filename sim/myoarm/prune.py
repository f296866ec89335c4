"""MyoArm without what its simulation never reads: the same physics bit for bit, faster steps (bpy-free).

myo-sim's arm sits on a torso scaffold that carries its own muscles' path points, and the
muscles :mod:`.spec` deletes leave theirs: the motion build keeps 183 of 1169 sites, and without
contacts no geom matters but the 31 that tendons wrap over. ``mj_kinematics`` still poses every
site and geom each step (25 of the motion build's 75 us per step on this machine). :func:`pruned`
compiles the build without them (sites and geoms no kept tendon, actuator, sensor or equality
uses; without contacts, every other geom and the contact pairs; the tendons that nothing uses and
that make no force of their own, myo-sim's four glenohumeral ligaments): 55 us per step.

How it stays exact: MjSpec deletes one element in time linear in the model (about 18 s for a
thousand sites), so the pruned model is compiled from the edited spec's XML with the unused
elements filtered out, each body's inertial written in (some bodies take theirs from the geoms
that go) and then every floating-point array of the compiled model is copied from the full
compile (by name for sites, geoms and tendons): the XML's printed numbers are not the spec's
doubles. ``tests/core/test_myoarm_prune.py`` checks every such array and a rollout bit for bit.
"""

import warnings
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from ...errors import SynergistError

# Per-element array families of MjModel, the count they run over and the object type their rows name.
_BY_INDEX = ("body_", "jnt_", "dof_", "actuator_", "eq_")
_BY_NAME = {"site_": mujoco.mjtObj.mjOBJ_SITE, "geom_": mujoco.mjtObj.mjOBJ_GEOM,
            "tendon_": mujoco.mjtObj.mjOBJ_TENDON}
_MODEL_WIDE = ("qpos0", "qpos_spring")
_STAT = ("meaninertia", "meanmass", "meansize", "extent", "center")


def unused(spec, contacts):
    """Names (tendons, sites, geoms) that no simulation of ``spec`` reads."""
    used = {a.target for a in spec.actuators if a.trntype == mujoco.mjtTrn.mjTRN_TENDON}
    for e in spec.equalities:
        if e.type == mujoco.mjtEq.mjEQ_TENDON:
            used |= {e.name1, e.name2}
    used |= {s.objname for s in spec.sensors}
    tendons = []
    for t in spec.tendons:
        passive = any(np.any(np.asarray(v, dtype=float) != 0)
                      for v in (t.stiffness, t.damping, t.frictionloss, t.armature))
        if t.name not in used and not passive and t.limited != mujoco.mjtLimited.mjLIMITED_TRUE:
            tendons.append(t.name)
    sites, geoms = set(used), set(used)
    for t in spec.tendons:
        if t.name in tendons:
            continue
        for w in t.path:
            if w.type == mujoco.mjtWrap.mjWRAP_SITE:
                sites.add(w.target.name)
            elif w.type in (mujoco.mjtWrap.mjWRAP_SPHERE, mujoco.mjtWrap.mjWRAP_CYLINDER):
                geoms.add(w.target.name)
                if w.sidesite is not None:
                    sites.add(w.sidesite.name)
    sites |= {a.target for a in spec.actuators if a.trntype == mujoco.mjtTrn.mjTRN_SITE}
    sites |= {n for a in spec.actuators for n in (a.refsite, a.slidersite) if n}
    for e in spec.equalities:
        if e.objtype == mujoco.mjtObj.mjOBJ_SITE:
            sites |= {e.name1, e.name2}
    gone_s = [s.name for s in spec.sites if s.name not in sites]
    gone_g = [] if contacts else [g.name for g in spec.geoms if not (g.name and g.name in geoms)]
    return tendons, gone_s, gone_g


def pruned(spec, model, contacts):
    """(the pruned compile of ``spec``, {"tendons", "sites", "geoms": how many went});
    ``model`` is ``spec`` compiled in full, ``contacts`` whether the build collides."""
    tendons, sites, geoms = unused(spec, contacts)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # myo-sim's "Attaching a spec with an empty prefix"
        root = ET.fromstring(spec.to_xml())
    # with contacts every geom stays (unnamed collision shapes cannot be matched by name)
    drop = {"site": set(sites), "geom": set() if contacts else set(geoms), "spatial": set(tendons)}
    world = root.find("worldbody")
    for parent in [world, *world.iter("body"), *root.iter("tendon")]:
        for el in list(parent):
            if el.tag in drop and el.get("name", "") in drop[el.tag]:
                parent.remove(el)
    if not contacts:
        for c in root.findall("contact"):
            root.remove(c)
    for b in world.iter("body"):  # the full compile's inertials (a body may take its own from geoms that go)
        i = model.body(b.get("name")).id
        for old in b.findall("inertial"):
            b.remove(old)
        el = ET.Element("inertial", mass=repr(float(model.body_mass[i])),
                        pos=" ".join(repr(float(v)) for v in model.body_ipos[i]),
                        quat=" ".join(repr(float(v)) for v in model.body_iquat[i]),
                        diaginertia=" ".join(repr(float(v)) for v in model.body_inertia[i]))
        b.insert(0, el)
    used_mesh = {g.get("mesh") for g in world.iter("geom") if g.get("mesh")}
    for asset in root.findall("asset"):
        for m in list(asset):
            if m.tag == "mesh" and m.get("name") not in used_mesh:
                asset.remove(m)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            small = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode")).compile()
    except ValueError as exc:
        raise SynergistError(f"myoarm: the pruned model does not compile ({exc})") from None
    _copy_arrays(model, small)
    return small, {"tendons": len(tendons), "sites": model.nsite - small.nsite, "geoms": model.ngeom - small.ngeom}


def _index(model, other, obj):
    """Rows of ``model`` for ``other``'s elements of type ``obj``, matched by name."""
    n = {mujoco.mjtObj.mjOBJ_SITE: other.nsite, mujoco.mjtObj.mjOBJ_GEOM: other.ngeom,
         mujoco.mjtObj.mjOBJ_TENDON: other.ntendon}[obj]
    rows = np.array([mujoco.mj_name2id(model, obj, mujoco.mj_id2name(other, obj, i) or "") for i in range(n)],
                    dtype=int)
    if np.any(rows < 0):
        raise SynergistError(f"myoarm: the pruned model has an unnamed or unknown {obj.name[6:].lower()}")
    return rows


def _copy_arrays(model, small):
    """Every floating-point per-element array of ``small`` from ``model`` (its full compile)."""
    if (model.nbody, model.njnt, model.nv, model.nu, model.neq, model.nq) != \
            (small.nbody, small.njnt, small.nv, small.nu, small.neq, small.nq):
        raise SynergistError("myoarm: the pruned model lost a body, joint, actuator or equality")
    counts = {"site_": (model.nsite, small.nsite), "geom_": (model.ngeom, small.ngeom),
              "tendon_": (model.ntendon, small.ntendon)}
    rows = {p: None if counts[p][0] == counts[p][1] else _index(model, small, o) for p, o in _BY_NAME.items()}
    for name in dir(small):
        if name.startswith("_"):
            continue
        dst = getattr(small, name)
        if not isinstance(dst, np.ndarray) or not np.issubdtype(dst.dtype, np.floating):
            continue
        src = getattr(model, name)
        if name.startswith(_BY_INDEX) or name in _MODEL_WIDE:
            dst[...] = src
        else:
            for p, r in rows.items():
                if name.startswith(p):
                    dst[...] = src if r is None else src[r]
    for k in dir(small.opt):  # the physics options (timestep, tolerances, gravity, ...)
        v = getattr(small.opt, k)
        if not k.startswith("_") and (isinstance(v, float) or (isinstance(v, np.ndarray) and
                                                                np.issubdtype(v.dtype, np.floating))):
            setattr(small.opt, k, getattr(model.opt, k))
    for k in _STAT:
        setattr(small.stat, k, getattr(model.stat, k))
