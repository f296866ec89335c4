"""Optimise the c_i F-curves with MyoArm (``settings.model = "myoarm"``): the simulated arm's
seven coordinates should hit the arm poses keyed in the target Action.

Like addon/scene/optimise.py (which looks this room up), in three job steps:

- :func:`gather` (main thread): from MyoArm's simulation inputs (``simulate_myoarm.gather``: rig
  bones and rest pose, W(t), C, the chest's motion), the c_i keys (``coefficient_keys.read``)
  and the targets: the frames at which the target Action keys a rotation of a driven arm bone
  (clavicle, upper arm, forearm, hand) on their nearest samples, with the samples where the
  target holds its end pose after the last key (``coefficient_keys.target_samples``), the rig
  evaluated there with the target Action
  (``arm_pose.measured_angles``: ISB angles relative to the chest bone and the rig's rest pose),
  turned into MyoArm coordinates in :func:`compute` (``sim.myoarm.targets.coordinates``: the
  shoulder's three solved so the model's humerus-thorax rotation is the rig's, as for markers). The Optimisation panel's
  three DoF rows weigh the shoulder (elv_angle, shoulder_elv, shoulder_rot), the elbow
  (elbow_flexion, pro_sup) and the wrist (flexion, deviation); an unticked row weighs 0.
- :func:`compute` (bpy-free): ``sim.myoarm.optimise.optimise_keys`` on the model Simulate
  bakes (``simulate_myoarm.arm``), from the same start (MyoArm's reference pose) on the same
  trunk, with the marching start and its screening, or, re-optimising after a small edit of the
  last result's keys (:func:`warm_start`), warm from that solve's Jacobian and regulariser (no
  march; kept in memory for this session); a DoF that no synergy-driven muscle
  crosses (``sim.myoarm.moment_arms``, e.g. the wrist without forearm channels) weighs
  ``pipeline.PASSIVE_WEIGHT`` times its row's weight; under the panel's Thesis protocol the four
  DoF Simulate prescribes from the target (``simulate_myoarm.protocol_dofs``) follow it here too
  and weigh 0, as ``--myoarm protocol=thesis``.
- ``optimise.apply`` (shared): backup Action, new keys, undo steps, re-simulation.
"""

import json
from collections import namedtuple

import numpy as np

import bpy

from ... import arm_pose, coefficient_keys
from . import simulate as simulate_myoarm
from ....bridge import fcurves
from ....props import preferences, settings
from .....errors import SynergistError

SCREEN = 24      # candidate starting levels per marching window (sim.myoarm.optimise.KeyProblem.march)
# Re-optimising after a small edit starts warm (sim.myoarm.optimise.WarmStart: no march, the last
# solve's Jacobian and regulariser) when no key is further than WARM_EDIT from the last result's.
WARM_EDIT = 0.25
WARM_KEEP = 4             # controls' Actions whose last solve is kept (in memory, this session)
WARM_MAX_BYTES = 64 << 20  # a Jacobian larger than this is not kept
_WARM = {}  # controls' Action name -> (the last result's key values (N x K), its WarmStart); newest last
LOOKAHEAD = 40   # samples of targets past each window
GROUPS = (("elv_angle", "shoulder_elv", "shoulder_rot"), ("elbow_flexion", "pro_sup"), ("flexion", "deviation"))
SHOWN = simulate_myoarm.SHOWN  # the panel's shoulder / elbow / wrist rows

MyoOptInputs = namedtuple("MyoOptInputs", "kind sim key_frames key_values target_idx target_angles weights "
                                          "action_name frame_start frames_per_sample max_iter threads reg_orig "
                                          "reg_effort key_step seed target_name method key_tol note warm",
                          defaults=("", False))
MyoOptInputs.__doc__ = ("sim: simulate_myoarm.MyoInputs; key_frames (N x K samples) / key_values (N x K); "
                        "target_idx (M,) samples, target_angles {ISB dof: (M,) rad} (the model's coordinates in "
                        "compute); weights {dof: w}; warm: may start from the last solve (warm_start); "
                        "the rest as optimise.OptInputs.")


def _keyed_frames(rig, names, action):
    """Sorted scene frames at which ``action`` keys a rotation channel of the pose bones ``names``."""
    frames = set()
    for fc in fcurves.all_fcurves(action, rig):
        p = fc.data_path
        if p.startswith("pose.bones") and p.split('"')[1] in names and "rotation" in p:
            frames.update(fcurves.read_keys(fc)[0].tolist())
    return np.array(sorted(frames), dtype=float)


target_angles = simulate_myoarm.target_angles  # (its home: the score of Simulate uses it too)


def targets(scene, inp):
    """(sample indices (M,), ISB angles {dof: (M,) rad}) of the target Action of ``inp`` (a
    ``simulate_myoarm.gather``) at its keyed arm-bone frames inside the simulated range where
    every angle is defined (main thread)."""
    if not inp.target_name:
        raise SynergistError(f"scene {scene.name}: no target Action to match (pick one in the Simulation panel)")
    rig = bpy.data.objects[inp.rig_name]
    target = bpy.data.actions[inp.target_name]
    names = list(arm_pose.driven(inp.bones).values())
    kf = _keyed_frames(rig, names, target)
    kf = kf[(kf >= inp.frames[0]) & (kf <= inp.frames[-1])]
    if kf.size < 2:
        raise SynergistError(f"Action {target.name}: fewer than 2 keyed rotation frames of the arm bones "
                             f"{', '.join(names)} in frames {inp.frames[0]:g}-{inp.frames[-1]:g}")
    fps = scene.render.fps / scene.render.fps_base
    idx, at = coefficient_keys.target_samples(kf, float(scene.frame_start), fps / inp.rate_hz, inp.sim_frames.size,
                                              f"Action {target.name}")
    ang = target_angles(bpy.context, rig, inp, target, at)
    ok = np.all(np.isfinite(np.column_stack(list(ang.values()))), axis=1)
    if ok.sum() < 2:
        raise SynergistError(f"Action {target.name}: the arm's angles are undefined at all but "
                             f"{int(ok.sum())} of its {ok.size} keyed frames")
    return idx[ok], {d: v[ok] for d, v in ang.items()}


def dof_weights(s):
    """{MyoArm DoF: weight} from the Optimisation panel's shoulder / elbow / wrist rows."""
    weights = {}
    for group, on, w in zip(GROUPS, s.opt_dofs, s.opt_weights):
        for d in group:
            weights[d] = coefficient_keys.typed(w) if on else 0.0
    if not any(weights.values()):
        raise SynergistError("optimise: no DoF selected to match (tick shoulder, elbow or wrist)")
    return weights


def model_inputs(inp, weights):
    """(arm, muscle map, trunk, weights with the passive DoF scaled) for ``inp`` (bpy-free)."""
    from .....sim.myoarm import moment_arms
    from .....workflows.myoarm_trial import PASSIVE_WEIGHT

    kin = tuple(inp.kinematic)
    a = simulate_myoarm.arm_of(inp)
    mm = a.muscle_map(inp.muscles)
    base = simulate_myoarm.drive(a, inp)  # the trunk and the protocol's prescribed DoF, as Simulate
    passive = moment_arms.passive_dofs(a.model, mm, inp.W, kin)
    # a prescribed DoF follows the target: nothing to fit there (weight 0, as workflows.myoarm_trial)
    return a, mm, base, {d: 0.0 if d in kin else w * (PASSIVE_WEIGHT if d in passive else 1.0)
                         for d, w in weights.items()}, passive


def gather(scene, inp, method=None, *, key_step, max_iter=None, reg_orig=None, reg_effort=None, threads=None,
           seed=None):
    """MyoArm's optimisation inputs from its simulation inputs ``inp`` (main thread); keywords as
    optimise.gather (``method``: always the keyframe method)."""
    from ..... import defaults

    s = settings(scene).sim
    action, key_frames, values, fs, per_sample, note = coefficient_keys.read(scene, inp, key_step)
    idx, ang = targets(scene, inp)
    weights = dof_weights(s)
    kfr = np.broadcast_to(np.asarray(key_frames, dtype=float), np.shape(values)).copy()
    return MyoOptInputs("myoarm", inp, kfr, np.array(values, dtype=float), idx, ang, weights, action.name,
                        fs, per_sample, int(s.opt_max_iter) if max_iter is None else max_iter,
                        preferences.worker_threads() if threads is None else threads,
                        coefficient_keys.typed(s.opt_reg_orig) if reg_orig is None else reg_orig,
                        coefficient_keys.typed(s.opt_reg_effort) if reg_effort is None else reg_effort,
                        key_step, defaults.OPTIMISE["seed"] if seed is None else seed, inp.target_name,
                        "KEYFRAMES", 0.0, note)


def compute(inp, progress=None, max_iter=None):
    """Optimise the c_i keys on MyoArm (bpy-free); raises errors.Cancelled when cancelled.
    Returns ``sim.myoarm.optimise.OptResult`` (its ``passive`` attribute: the passive DoF)."""
    from ....jobs import as_progress
    from .....sim.myoarm import optimise as MO, targets as Tg

    if inp.method != "KEYFRAMES":
        raise SynergistError(f"optimise: MyoArm optimises the c_i keys (method KEYFRAMES, not {inp.method})")
    progress = as_progress(progress)
    progress(0.0, "MyoArm: building the model")
    a, mm, base, weights, passive = model_inputs(inp.sim, inp.weights)
    Wm = np.asarray(mm.weights(inp.sim.W))
    Wm = Wm.max(axis=0) if Wm.ndim == 3 else Wm
    c_max = np.maximum(1.0, 1.0 / np.maximum(Wm.max(axis=0), 1e-6))  # synergy i can saturate its strongest muscle
    T = inp.sim.C.shape[1]
    q, _ = Tg.coordinates(a.model, inp.target_angles)  # the model's own shoulder coordinates
    warm = warm_start(inp.action_name, inp.key_values) if inp.warm else None
    res = MO.optimise_keys(a.model, mm, inp.sim.W, inp.key_frames, inp.key_values, inp.target_idx, q,
                           inp.sim.rate_hz, T, weights, inp.reg_orig, inp.reg_effort,
                           C_orig=np.clip(inp.sim.C, 0.0, c_max[:, None]), q0=np.zeros(7), base=base,
                           max_iter=inp.max_iter if max_iter is None else int(max_iter), threads=inp.threads,
                           seed=inp.seed, march=True, lookahead=LOOKAHEAD, screen=SCREEN, c_max=c_max,
                           progress=progress, cancel=progress.cancelled, warm=warm)
    res.start = "warm" if res.started_warm else "march"
    if inp.warm:
        keep_warm(inp.action_name, res)
    res.passive = passive
    res.c_max = c_max  # the keys' bounds: the controls' ranges (optimise.apply)
    return res


def warm_start(action_name, key_values):
    """The kept WarmStart of the last optimisation of the controls' Action ``action_name`` when
    the keys ``key_values`` (N x K) are within WARM_EDIT of its result (a small edit), else None."""
    prev = _WARM.get(action_name)
    v = np.asarray(key_values, dtype=float)
    if prev is None or prev[0].shape != v.shape or np.max(np.abs(prev[0] - v), initial=0.0) > WARM_EDIT:
        return None
    return prev[1]


def keep_warm(action_name, res):
    """Keep ``res``'s WarmStart for the next optimisation of ``action_name`` (at most WARM_KEEP)."""
    _WARM.pop(action_name, None)
    w = getattr(res, "warm", None)
    if w is None or w.jacobian.nbytes > WARM_MAX_BYTES:
        return
    _WARM[action_name] = (np.array(res.key_values, dtype=float), w)
    while len(_WARM) > WARM_KEEP:
        _WARM.pop(next(iter(_WARM)))


def report(res):
    """JSON text of a MyoArm optimisation: every DoF's weight and r^2 before/after, the seed."""
    return json.dumps({"model": "myoarm", "table": res.table(), "passive_dofs": list(getattr(res, "passive", ())),
                       "iterations": res.iterations, "seconds": res.seconds, "seed": res.seed,
                       "rollouts": float(res.rollouts), "start": getattr(res, "start", "march"),
                       "message": res.message}, indent=1)


def blend_report(inp, results, **extra):
    """The JSON of ``synergist optimise --blend`` on a MyoArm scene: :func:`gather`'s inputs and
    ``results`` {"keyframes": :func:`compute`'s}; the "keyframes" entry holds :func:`report`'s
    table (every DoF's weight and r^2 before/after, as Optimise writes it on the controls'
    Action), r^2 per DoF and the new keys (samples, values)."""
    res = results["keyframes"]
    C = np.asarray(inp.sim.C, dtype=float)
    out = {"model": "myoarm", "seed": int(inp.seed), "rate_hz": float(inp.sim.rate_hz), "n_synergies": int(C.shape[0]),
           "n_frames": int(C.shape[1]), "n_targets": int(np.size(inp.target_idx)),
           "settings": {"weights": dict(inp.weights), "reg_orig": inp.reg_orig, "reg_effort": inp.reg_effort,
                        "max_iter": inp.max_iter, "threads": inp.threads, "lookahead": LOOKAHEAD, "screen": SCREEN,
                        "start": "the scene's coefficients (not perturbed)"},
           "keyframes": {**json.loads(report(res)), "r2_before": dict(res.r2_before), "r2_after": dict(res.r2_after),
                         "objective_before": float(res.objective_before), "objective_after": float(res.objective_after),
                         **{k: getattr(res, k) for k in ("r2_targets_before", "r2_targets_after") if hasattr(res, k)},
                         "key_frames": np.asarray(res.key_frames).tolist(),
                         "key_values": np.asarray(res.key_values).tolist()}}
    out.update(extra)
    return out
