"""Simulate the character with MyoArm (``settings.model = "myoarm"``): a = W c(t) -> MyoArm's published
muscles (``sim.arm.load_arm("myoarm")``: ``defaults.MYOARM_BUILD``) -> its 7 arm coordinates and the coupled
shoulder girdle -> full 3D rotations of the rig's clavicle, upper arm, forearm and hand
(``sim/rig_pose.py``: MoBL coordinates -> ISB angles -> bone-local rotations from the rig's own
rest pose), baked into ``<rig> Synergist sim`` like the thesis arm's simulate
(addon/scene/simulate.py looks this room up).

- :func:`gather` (main thread): the rig's driven bones and rest pose (``arm_pose``), frames,
  W(t), C, the muscle names of the controls object, and the chest bone's evaluated pose at
  every frame (once when nothing keys, drives or constrains it or its parents);
- :func:`compute` (bpy-free): the EMG-channel -> muscle map (``arm.muscle_map``: the report
  says what drives each muscle), the trunk (:func:`trunk`: MyoArm's base follows the rig's
  thorax in the world, so gravity and the chest's accelerations act on the arm as the
  character stands, leans or lies), one MuJoCo rollout, the clavicle's rotation about the
  thorax axes from the coupled girdle joints, the bone rotations, and (toggle) each muscle's
  tendon path (MuJoCo's tendon/site wrap points, ``mj_fwdPosition``) at every baked frame;
- the score: r^2 per DoF of the 7 coordinates against the target Action's arm pose at every
  scene frame (the rig posed by it, turned into MyoArm's coordinates as Optimise's targets;
  :func:`r2_per_dof`): the panel's three rows, all seven as JSON on the sim Action (``R2_KEY``);
- the protocol (the panel's ``myoarm_protocol``): "THESIS" prescribes elv_angle, shoulder_rot,
  pro_sup and deviation from the target Action (``sim.myoarm.targets.prescribed``, the command
  line's ``--myoarm protocol=thesis``), the muscles drive the other three; "ALL" all seven;
- :func:`apply` (main thread): the sim Action (a copy of the target Action without the arm
  bones' transform curves; no other bone is touched), and the muscle paths as one curve
  object per muscle in the collection ``<rig> muscle paths`` (its points keyed per frame,
  parented to the rig, placed by the thorax frames, scaled by the upper-arm length and
  carried by the posed chest bone). Live updates re-bake the bones only; Simulate redraws
  the paths.

Cost (bench/live_myoarm.py, a 2 s clip at 100 fps on this 2-core machine): a live update
after an edit of the middle key, resumed at the checkpoint before it, 41 ms all at once (half
of it the rollout), 11 ms to the shown frame with the playhead at the edited key (``until``),
against 11 ms for the thesis arm; a full Simulate with the muscle paths 0.26-0.4 s.

The simulation starts from MyoArm's reference pose (arm hanging, forearm neutral). Frames: the
scene's when the scene rate divides the 500 Hz physics rate, else 100 Hz interpolated back.
"""

import time
from collections import namedtuple

import numpy as np

import bpy

from ... import arm_pose, armature, controls as ctl
from .. import common
from ....bridge import fcurves
from ....props import settings
from .....errors import SynergistError
from .....sim import rig_pose as RP

MyoInputs = namedtuple("MyoInputs", "kind rig_name bones rest frames sim_frames rate_hz muscles W C "
                                    "target_name controls_name paths chest_world chest_arm scalings target_angles "
                                    "kinematic prescribed_angles",
                       defaults=("", None, (), None))
MyoInputs.__doc__ = ("Plain inputs of a MyoArm bake: the rig's bones (armature.ArmBones) and rest pose "
                     "(rig_pose.RestArm), scene frames (T,), simulation frames (S,) at rate_hz, the controls' "
                     "muscle names, W (S x muscles x N), C (N x S), the chest bone's world matrices at the "
                     "simulation frames (S x 4 x 4; the rig object's without a chest bone) and its armature-space "
                     "matrices at the scene frames (T x 4 x 4, or None); scalings: the Adapt result's JSON ('' published); "
                     "target_angles: the target Action's ISB arm angles {dof: (T,) rad} at the scene frames (the rig "
                     "posed by it, as Optimise gathers its targets), or None without a target; kinematic: the DoF "
                     "prescribed from the target (the panel's protocol, :data:`PROTOCOLS`), prescribed_angles: the "
                     "target's ISB angles at the simulation frames they follow (None when nothing is prescribed).")
MyoOutput = namedtuple("MyoOutput", "q local paths seconds r2 report sim_seconds angles run poses keep baked",
                       defaults=(None, None, 0, None))
MyoOutput.__doc__ = ("q (T x 7 rad, MoBL coordinates at the scene frames), local {segment: T x 3 x 3}, "
                     "paths {muscle: T x K x 3 armature-space m} or None, seconds (s, all of compute), "
                     "r2 {MyoArm DoF: r^2} against the target Action's arm pose at every scene frame where it is "
                     "defined (MyoArm's 7 coordinates, sim.myoarm.targets.coordinates), or None; report (muscle map), sim_seconds (s, the rollout alone), angles {ISB dof: (T,) rad} "
                     "baked (shoulder from the model's humerus-thorax rotation, the rest by the relations of analysis/angles); "
                     "run (sim.resume.Run: the rollout with its checkpoints, for the next live update) and poses "
                     "(clavicle and humerus-thorax rotations and the latter's raw YXY Euler angles per frame, re-used where the "
                     "rollout did not change), "
                     "keep (the first frames whose rotations equal the previous output's: 0 for a full simulation), "
                     "baked ({'now': filled by apply with each bone's quaternions and values, 'prev': the previous "
                     "output's 'now'}).")

_ARM = {}
R2_KEY = "synergist_r2"  # JSON {MyoArm DoF: r^2} of the last Simulate, on the sim Action
SHOWN = ("shoulder_elv", "elbow_flexion", "flexion")  # the panel's shoulder / elbow / wrist rows (the thesis's
# three muscle-driven DoF)


def arm(scalings="", kinematic=()):
    """The MyoArm model (built once: fingers locked, contacts off, girdle coupled; ``kinematic``:
    the DoF it prescribes, as ``--myoarm kinematic=...``), with the muscle-group scalings of
    ``scalings`` (Adapt's JSON, :func:`scalings_of`) when given."""
    key = "arm" if not kinematic else ("arm", tuple(kinematic))
    if key not in _ARM:
        from .....sim.arm import load_arm

        # defaults.MYOARM_BUILD, as the command line (--myoarm protocol=thesis: kinematic=...)
        _ARM[key] = load_arm("myoarm", kinematic=tuple(kinematic)) if kinematic else load_arm("myoarm")
    if not scalings:
        return _ARM[key]
    hit = _ARM.get(("adapted", key))
    if hit is None or hit[0] != scalings:
        import copy

        from .....sim.myoarm import adapt as MA

        base = _ARM[key]
        model = MA.apply(copy.copy(base.model), scalings_of(scalings), MA.published(base.model))
        _ARM[("adapted", key)] = hit = (scalings, type(base)(model, base.options, base.removed))
    return hit[1]


def arm_of(inp):
    """:func:`arm` of the inputs ``inp`` (its scalings and the DoF its protocol prescribes)."""
    kin = tuple(getattr(inp, "kinematic", ()) or ())
    return arm(getattr(inp, "scalings", ""), kin) if kin else arm(getattr(inp, "scalings", ""))


def protocol_dofs(protocol):
    """The DoF MyoArm prescribes from the target under the panel's ``protocol`` ("ALL": none;
    "THESIS": all but shoulder elevation, elbow and wrist flexion, the command line's
    ``--myoarm protocol=thesis``)."""
    from ..... import defaults

    if protocol not in PROTOCOLS:
        raise SynergistError(f"MyoArm: protocol {protocol!r} is not one of {', '.join(PROTOCOLS)}")
    return () if protocol == "ALL" else tuple(defaults.MYOARM_THESIS_PROTOCOL)


PROTOCOLS = ("ALL", "THESIS")  # the Simulation panel's MyoArm protocol (props/sim.py: myoarm_protocol)


def drive(a, inp):
    """The base trajectory of ``inp`` on the arm ``a``: the trunk (:func:`trunk`) and, under a
    protocol that prescribes DoF, their target coordinates (``sim.myoarm.targets.prescribed``)."""
    from .....sim.myoarm import targets as Tg

    kin = tuple(getattr(inp, "kinematic", ()) or ())
    hit = _ARM.get("trunk")  # live updates re-use the gathered chest motion: one base for all
    if hit is not None and hit[0] is inp.chest_world and hit[1] == inp.rate_hz:
        base = hit[2]
    else:
        base = trunk(a.model, inp.rest, inp.chest_world, inp.rate_hz)
        _ARM["trunk"] = (inp.chest_world, inp.rate_hz, base)
    if not kin:
        return base
    qs, _ = Tg.coordinates(a.model, inp.prescribed_angles)
    return Tg.prescribed(base, qs, kin)


def scalings_of(text):
    """{group: (F0 x, l_o x)} from the scene's ``myoarm_scalings`` JSON, checked."""
    import json

    try:
        data = json.loads(text)
        out = {str(g): (float(v[0]), float(v[1])) for g, v in data.items()}
    except (ValueError, TypeError, KeyError, IndexError, AttributeError):
        raise SynergistError(f"MyoArm: the adapted scalings {text[:60]!r} are not JSON {{group: [F0 x, l_o x]}}") from None
    from .....sim.myoarm import adapt as MA

    for g, (f, l) in out.items():
        if not (MA.F0_BOUNDS[0] <= f <= MA.F0_BOUNDS[1] and MA.LO_BOUNDS[0] <= l <= MA.LO_BOUNDS[1]):
            raise SynergistError(f"MyoArm: adapted scaling {g} = ({f:g}, {l:g}) outside F0 x {MA.F0_BOUNDS} / "
                                 f"l_o x {MA.LO_BOUNDS}")
    return out


def paths_collection_name(rig_name):
    return f"{rig_name} muscle paths"


def simulation_frames(scene, frames, timestep_s=0.002):
    """(sim frames, rate Hz): the scene frames when the scene rate divides the 500 Hz physics rate, else 100 Hz."""
    return common.simulation_frames(scene, frames, timestep_s)


def gather(scene, rig, controls, frames, target):
    """Plain inputs (main thread): ``rig``, ``controls``, scene ``frames`` and the ``target``
    Action (or None) as addon/scene/simulate.py resolved them."""
    from ....props.sim import bone_names

    s = settings(scene).sim
    ab = armature.detect_arm(rig, bone_names(s))
    rest = arm_pose.rest_arm(rig, ab)
    if frames.size < 2:
        raise SynergistError(f"scene {scene.name}: the frame range {scene.frame_start}-{scene.frame_end} is too short")
    sim_frames, rate = simulation_frames(scene, frames)
    muscles, W, C = ctl.sample_synergies(controls, sim_frames)
    # the trunk: the chest bone's (or the rig object's) evaluated pose at every frame if it moves
    if arm_pose.moves(rig, ab.chest):
        world, _ = arm_pose.evaluated_matrices(bpy.context, rig, ab.chest, sim_frames)
        _, chest_arm = arm_pose.evaluated_matrices(bpy.context, rig, ab.chest, frames) if ab.chest else (None, None)
    else:
        world, arm1 = arm_pose.evaluated_matrices(bpy.context, rig, ab.chest, sim_frames[:1])
        world = np.repeat(world, sim_frames.size, axis=0)
        chest_arm = np.repeat(arm1, frames.size, axis=0) if ab.chest else None
    ang = pres = None
    kin = protocol_dofs(s.myoarm_protocol)
    if target is not None:  # the score's reference: the rig posed by the target Action, as Optimise's targets
        from types import SimpleNamespace

        where = SimpleNamespace(bones=ab, rest=rest)
        ang = target_angles(bpy.context, rig, where, target, frames)
        if kin:
            pres = ang if sim_frames is frames else target_angles(bpy.context, rig, where, target, sim_frames)
    elif kin:
        raise SynergistError(f"scene {scene.name}: the thesis protocol prescribes {', '.join(kin)} from the target "
                             f"Action: pick one in the Simulation panel (or the protocol All 7 DoF)")
    return MyoInputs("myoarm", rig.name, ab, rest, frames, sim_frames, rate, list(muscles), W, C,
                     target.name if target is not None else "", controls.name, bool(s.muscle_paths),
                     world, chest_arm, s.myoarm_scalings, ang, kin, pres)


def static_inputs(inp):
    """(inputs, None) that live updates keep between edits: no muscle paths (Simulate redraws them);
    the model is cached here (:func:`arm`)."""
    return inp._replace(paths=False), None


def with_synergies(scene, inp, muscles, W, C):
    """``inp`` with newly sampled W (S x muscles x N), C and the controls' muscle names (live updates)."""
    return inp._replace(W=W, C=C, muscles=list(muscles))


def _rest_qpos(model, rest, data):
    """qpos of MyoArm at the rig's rest pose (its ISB angles as MoBL coordinates, the coupled
    girdle joints on their constraints, the base at rest), posed on ``data`` (an MjData of its
    own, not the model's first, which rollouts step and may hold a throw's state)."""
    from .....sim.myoarm import simulate as MS

    q7 = RP.mobl_from_isb({k: np.array([v]) for k, v in rest.rest_angles.items()})[0]
    return MS.initial_state(model, q0=q7, data=data)[0, 1:1 + model.nq]


def _orth(R):
    """The nearest rotations to R (T x 3 x 3; e.g. a scaled object matrix)."""
    U, _, Vt = np.linalg.svd(R)
    return U @ Vt


def trunk(model, rest, chest, rate_hz):
    """The base trajectory (``sim.myoarm.base``) of the rig's thorax in the world: its anatomical
    frame from the chest bone's evaluated pose (``chest``: world T x 4 x 4 matrices, bone Y up,
    the tail as the sternal notch) or, without a chest bone, from the rig object's own axes."""
    from .....sim.myoarm import base as MB, spec as Sp

    W = np.asarray(chest, dtype=float)
    C = rest.frames["thorax_bone"].T @ rest.frames["thorax"]  # chest bone -> thorax axes
    axes = _orth(W[:, :3, :3]) @ C
    length = float(np.linalg.norm(rest.chest[1] - rest.chest[0])) if rest.chest is not None else 0.0
    origin = W[:, :3, 3] + W[:, :3, 1] * length  # the chest's tail (pose matrices: Y along the bone, unit scale)
    return MB.from_thorax(origin, axes, rate_hz, Sp.base_point(model))


def _kinematics(model, qpos_t, rest, want_paths, muscle_names, chest_arm=None):
    """Clavicle rotations about the thorax axes (T x 3 x 3) relative to the rig's rest pose,
    the muscle paths in the rig's armature space (or None) and the humerus-thorax rotations
    (T x 3 x 3, the model's thoracohumeral pose). The base's motion is taken
    out (the torso scaffold's pose); ``chest_arm`` (T x 4 x 4 armature-space chest matrices,
    or None) puts the paths back onto the rig's posed chest."""
    import mujoco

    from .....sim.myoarm import spec as Sp

    A0 = Sp.THORAX_AXES0
    clav = model.body("clavicle_r").id
    hum, ulna = model.body("humerus_r").id, model.body("ulna_r").id
    torso = model.body(Sp.BASE_BODY).id
    thorax = model.body("torso").id  # its axes are the ISB thorax's (as in sim/myoarm/targets.py)
    hit = _ARM.get("rest_pose")  # the model at the rig's rest pose: the same for every live update
    if hit is not None and hit[0] is model and hit[1] is rest:
        data, (Rc0, gh0, x0, X0, hum_len) = hit[2], hit[3]
    else:
        data = mujoco.MjData(model)
        data.qpos[:] = _rest_qpos(model, rest, data)
        mujoco.mj_kinematics(model, data)
        Rc0 = data.xmat[clav].reshape(3, 3).copy()
        gh0 = data.xpos[hum].copy()
        x0, X0 = data.xpos[torso].copy(), data.xmat[torso].reshape(3, 3).copy()
        hum_len = float(np.linalg.norm(data.xpos[ulna] - data.xpos[hum]))
        _ARM["rest_pose"] = (model, rest, data, (Rc0, gh0, x0, X0, hum_len))
    T = qpos_t.shape[0]
    bodies = [torso, clav, thorax, hum]
    X = np.empty((T, 4, 9))
    if want_paths:
        b = rest.bones["humerus"]
        scale = float(np.linalg.norm(b.tail - b.head)) / hum_len
        M = rest.frames["thorax"] @ A0.T * scale
        tendons = {m: model.actuator_trnid[model.actuator(m).id, 0] for m in muscle_names}
        tids = np.array(list(tendons.values()), dtype=int)
        P = data.wrap_xpos.reshape(-1, 3).shape[0]
        pts, obj = np.empty((T, P, 3)), np.empty((T, P), dtype=int)
        adr, num = np.empty((T, tids.size), dtype=int), np.empty((T, tids.size), dtype=int)
        xb = np.empty((T, 3))
    for t in range(T):  # the model per frame (with its tendons' paths if wanted); the products at once below
        data.qpos[:] = qpos_t[t]
        if not want_paths:
            mujoco.mj_kinematics(model, data)
        else:
            mujoco.mj_fwdPosition(model, data)
            xb[t] = data.xpos[torso]
            pts[t] = data.wrap_xpos.reshape(-1, 3)
            obj[t] = data.wrap_obj.reshape(-1)
            adr[t], num[t] = data.ten_wrapadr[tids], data.ten_wrapnum[tids]
        X[t] = data.xmat[bodies]
    X = X.reshape(T, 4, 3, 3)
    Xb = X[:, 0] @ X0.T  # the base's rotation from rest (world)
    D = A0.T @ np.swapaxes(Xb, 1, 2) @ X[:, 1] @ Rc0.T @ A0
    R_th = np.swapaxes(X[:, 2], 1, 2) @ X[:, 3]
    if not want_paths:
        return D, None, R_th
    pts = (pts - xb[:, None]) @ Xb + x0  # undo the base motion (row vectors: Xb^T p)
    pts = (pts - gh0) @ M.T + b.head
    if chest_arm is not None:  # follow the rig's posed chest
        Ct = _orth(chest_arm[:, :3, :3]) @ rest.frames["thorax_bone"].T
        pts = (pts - rest.chest[0]) @ np.swapaxes(Ct, 1, 2) + chest_arm[:, None, :3, 3]
    # pulleys (obj -2) split a path: drawn as one polyline. A muscle's k-th kept point in frame t is
    # where the row's running count of kept points first reaches the count before its range + k + 1
    # (rows offset by P + 1 so that one sorted search serves every frame); shorter paths repeat their last.
    csum = np.concatenate([np.zeros((T, 1), dtype=int), np.cumsum(obj != -2, axis=1)], axis=1)
    rows = np.arange(T)[:, None]
    flat = (csum[:, 1:] + rows * (P + 1)).ravel()
    paths = {}
    for i, m in enumerate(tendons):
        a0 = csum[rows[:, 0], adr[:, i]]
        cnt = csum[rows[:, 0], adr[:, i] + num[:, i]] - a0
        k = np.minimum(np.arange(int(cnt.max()))[None], cnt[:, None] - 1)
        j = np.searchsorted(flat, (a0[:, None] + k + 1) + rows * (P + 1)) - rows * P
        paths[m] = pts[rows, j]
    return D, paths, R_th


def compute(inp, progress=None, model=None, previous=None, until=None):
    """Simulate ``inp`` with MyoArm (bpy-free); raises errors.Cancelled when ``progress`` is cancelled.
    ``previous``: the last :data:`MyoOutput` of the same inputs but other synergies (a live
    update): the rollout resumes at its last checkpoint before the first changed excitation
    (``sim.resume``) and the rig poses of the frames before it are re-used; the result equals
    a full simulation. ``until`` (with ``previous``; a frame index, the live update's shown
    frame): the rollout stops at the first checkpoint at or after it; the frames after it keep
    ``previous``'s poses (``out.run.complete`` is False) until a call with ``previous`` = this
    output goes on from there (then equal to a full simulation); r2 stays ``previous``'s meanwhile."""
    from ....jobs import as_progress
    from .....sim.myoarm import simulate as MS

    t0 = time.perf_counter()
    progress = as_progress(progress)
    progress(0.0, "MyoArm: building the model" if "arm" not in _ARM else "MyoArm: simulating")
    a = arm_of(inp)
    mm = _muscle_map(a, inp.muscles)
    u = mm.excitations(inp.W, inp.C)
    progress(0.2, "MyoArm: simulating")
    base = drive(a, inp)
    sf, fr = np.asarray(inp.sim_frames, dtype=float), np.asarray(inp.frames, dtype=float)
    T = fr.size
    splice = (previous is not None and previous.poses is not None and not inp.paths
              and previous.q.shape[0] == T)  # the frames' poses can be spliced with previous's
    until_s = None  # the simulation sample the shown frame needs (interpolated: the one at or after it)
    if splice and until is not None:
        until_s = int(np.searchsorted(sf, fr[int(np.clip(until, 0, T - 1))], side="left"))
    t_sim = time.perf_counter()
    run = MS.run_resumable(a.model, u, inp.rate_hz, base=base,
                           previous=getattr(previous, "run", None) if previous is not None else None,
                           until=until_s)
    sim_s = time.perf_counter() - t_sim
    inf = MS.info(a.model)
    qpos = run.states[:, 1:1 + a.model.nq]
    q = run.states[:, 1 + inf.qadr]
    if inp.sim_frames is not inp.frames:  # 100 Hz back onto the scene's frames
        q = np.column_stack([np.interp(fr, sf, q[:, j]) for j in range(q.shape[1])])
        qpos = np.column_stack([np.interp(fr, sf, qpos[:, j]) for j in range(qpos.shape[1])])
    # scene frames [0, hi) come from this run's samples (a stopped run: the rest are previous's),
    # frames [0, keep) from samples it shares with the run it resumed
    hi = T if run.complete else int(np.searchsorted(fr, sf[run.valid], side="right"))
    keep = 0
    if run.resumed and splice:
        keep = min(int(np.searchsorted(fr, sf[run.changed_from - 1], side="right")), hi)
    if hi < T:
        q = np.concatenate([q[:hi], previous.q[hi:]])
    r2 = r2_per_dof(a.model, q, inp.target_angles) if hi == T else previous.r2  # a stopped run: the last whole one's
    spliced = keep or hi < T
    baked = {"now": {}, "prev": previous.baked["now"] if spliced and previous.baked is not None else None, "upto": hi}
    progress(0.6, "MyoArm: posing the rig")
    if keep >= hi:  # no frame this run changed: every pose the previous output's
        return MyoOutput(q, previous.local, None, time.perf_counter() - t0, r2, mm.report(), sim_s, previous.angles,
                         run, previous.poses, keep, baked)
    D, paths, R_th = _kinematics(a.model, qpos[keep:hi], inp.rest, inp.paths, a.muscles,
                                 inp.chest_arm[keep:hi] if inp.chest_arm is not None else None)
    yxy = RP.shoulder_euler(R_th)  # frame by frame: the kept frames' are the previous output's
    if spliced:
        D, R_th, yxy = (np.concatenate([previous.poses[i][:keep], x, previous.poses[i][hi:]])
                        for i, x in enumerate((D, R_th, yxy)))
    angles = RP.isb_from_mobl(q)
    angles.update(RP.shoulder_angles_of_euler(yxy))  # the model's own thoracohumeral rotation
    if spliced:  # rotations per frame: the unchanged frames' from the previous output
        new = RP.local_rotations(inp.rest, {d: v[keep:hi] for d, v in angles.items()}, clavicle=D[keep:hi])
        local = {seg: np.concatenate([previous.local[seg][:keep], new[seg], previous.local[seg][hi:]]) for seg in new}
    else:
        local = RP.local_rotations(inp.rest, angles, clavicle=D)
    progress(1.0, "done")
    return MyoOutput(q, local, paths, time.perf_counter() - t0, r2, mm.report(), sim_s, angles, run,
                     (D, R_th, yxy), keep, baked)


def _muscle_map(a, muscles):
    """``a.muscle_map(muscles)``, built once for a live update's every edit (same arm, same channels)."""
    hit = _ARM.get("muscle_map")
    if hit is None or hit[0] is not a or hit[1] != tuple(muscles):
        hit = _ARM["muscle_map"] = (a, tuple(muscles), a.muscle_map(muscles))
    return hit[2]


def r2_per_dof(model, q, target_angles):
    """{MyoArm DoF: r^2} of the simulated coordinates ``q`` (T x 7 rad) against the ISB angles
    ``target_angles`` {dof: (T,) rad} turned into MyoArm's coordinates (``sim.myoarm.targets.coordinates``,
    the shoulder solved on ``model``), at the frames where all seven are defined; None without targets."""
    if target_angles is None:
        return None
    from .....sim.myoarm import optimise as MO, targets as Tg

    hit = _ARM.get("target_q")  # live updates score against the same target again and again
    if hit is not None and hit[0] is model and hit[1] is target_angles:
        qt = hit[2]
    else:
        qt, _ = Tg.coordinates(model, target_angles)
        _ARM["target_q"] = (model, target_angles, qt)
    ok = np.flatnonzero(np.all(np.isfinite(qt), axis=1))
    if ok.size < 2:
        return None
    return MO.r2_at(q, ok, qt[ok])


def target_angles(context, rig, inp, target, frames):
    """ISB angles {dof: (T,) rad} of the rig posed by ``target`` at scene ``frames`` (``inp``: its
    ``bones`` and ``rest`` pose, e.g. ``simulate_myoarm.gather``'s); the rig's own Action is put back."""
    saved = fcurves.active_action(rig)
    try:
        fcurves.assign(rig, target)
        ang = arm_pose.measured_angles(context, rig, inp.bones, inp.rest, frames)
    finally:
        fcurves.assign(rig, saved)
    return {d: np.asarray(ang[d], dtype=float) for d in RP.ISB_DOFS}


def _new_sim_action(rig, inp, names):
    target = bpy.data.actions.get(inp.target_name) if inp.target_name else None
    return fcurves.fresh_action(common.sim_action_name(rig), rig, target,
                                set().union(*(arm_pose._transform_paths(n) for n in names)))


def remove_paths(rig_name):
    coll = bpy.data.collections.get(paths_collection_name(rig_name))
    if coll is None:
        return
    for obj in list(coll.objects):
        data = obj.data
        act = fcurves.active_action(data) if data is not None else None
        bpy.data.objects.remove(obj)
        if data is not None and data.users == 0:
            bpy.data.curves.remove(data)
        if act is not None and act.users == 0:
            bpy.data.actions.remove(act)
    bpy.data.collections.remove(coll)


def draw_paths(scene, rig, frames, paths):
    """One curve object per muscle (points keyed at ``frames``) in ``<rig> muscle paths``."""
    remove_paths(rig.name)
    coll = bpy.data.collections.new(paths_collection_name(rig.name))
    scene.collection.children.link(coll)
    for m, P in paths.items():
        cu = bpy.data.curves.new(f"{rig.name} {m}", "CURVE")
        cu.dimensions = "3D"
        cu.bevel_depth = 0.002
        sp = cu.splines.new("POLY")
        sp.points.add(P.shape[1] - 1)
        co = np.concatenate([P[0], np.ones((P.shape[1], 1))], axis=1)
        sp.points.foreach_set("co", co.astype(np.float32).ravel())
        obj = bpy.data.objects.new(f"{rig.name} {m}", cu)
        coll.objects.link(obj)
        obj.parent = rig
        act = fcurves.new_action(f"{rig.name} {m} path", id_type="CURVE")
        fcurves.assign(cu, act)
        for k in range(P.shape[1]):
            for i in range(3):
                fc = fcurves.ensure(act, f"splines[0].points[{k}].co", index=i, id_data=cu)
                fcurves.write_keys(fc, frames, P[:, k, i], interpolation="LINEAR")
    coll["synergist_muscles"] = len(paths)
    return coll


def apply(scene, inp, out, rebuild=True):
    """Bake ``out`` into the sim Action (and the muscle paths); returns the Action."""
    rig = bpy.data.objects[inp.rig_name]
    s = settings(scene).sim
    common.keep_target(s, inp.target_name)
    drv = arm_pose.driven(inp.bones)
    action = s.sim_action if not rebuild else None
    if action is None or action.name != common.sim_action_name(rig):
        action = _new_sim_action(rig, inp, list(drv.values()))
    baked = out.baked or {}
    prev = None if rebuild else baked.get("prev")
    arm_pose.bake(rig, drv, out.local, inp.frames, action, inp.rest, fast=not rebuild,
                  keep=out.keep if prev is not None else 0, previous=prev, cache=baked.get("now"),
                  upto=baked.get("upto") if prev is not None else None)
    action["synergist_model"] = "myoarm"
    action["synergist_rest_pose"] = inp.rest.describe()
    action["synergist_convention"] = RP.CONVENTION
    s.sim_action = action
    if out.r2 is not None:  # the panel's shoulder / elbow / wrist rows; all seven on the sim Action
        import json

        s.r2 = [out.r2[d] for d in SHOWN]
        action[R2_KEY] = json.dumps(out.r2)
    s.has_result = out.r2 is not None
    s.sim_seconds = out.seconds
    if out.paths is not None:
        draw_paths(scene, rig, inp.frames, out.paths)
    elif rebuild:
        remove_paths(rig.name)
    common.show(rig, s, action)
    return action
