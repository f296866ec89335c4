"""Simulate the character with the thesis arm (``settings.model = "thesis"``): a(t) = W c(t) on
the six muscles m1..m6 (the scene's muscle map picks their EMG rows) -> the three hinges built
from the rig's mapped bones -> the hinge angles baked onto those bones
(addon/scene/simulate.py looks this room up).

- :func:`gather` (main thread): the bone map and the description (the adapted one if the scene
  holds one, else built from the rig), the simulation frames, W(t) rows m1..m6, C, the target
  angles (the target Action converted with addon/scene/armature.py's convention) and q0, qd0;
- :func:`compute` (bpy-free): the simulation and r^2 per DoF;
- :func:`apply` (main thread): the sim Action is a copy of the target Action whose mapped arm
  bones' rotation curves are replaced by the simulated angles (the rest of the body keeps its
  animation; the mocap's swing off each hinge is kept); the rig shows it.

Frames: when the scene rate is not a whole fraction of the 1 kHz physics rate (24, 30 fps) the
simulation runs at 100 Hz on fractional frames and the angles are interpolated back.
"""

import json
import time
from collections import namedtuple

import numpy as np

import bpy

from ... import armature, controls as ctl
from .. import common
from ....bridge import fcurves
from ....jobs import as_progress
from ....props import settings
from ....props.sim import bone_axes, bone_names, emg_map
from .....errors import SynergistError
from .....sim.thesis import description as sim_desc
from .....sim.thesis import model as sim_model
from .....sim.thesis import simulate as sim

SimInputs = namedtuple("SimInputs", "rig_name bones axes desc frames sim_frames rate_hz W C q_target "
                                    "q0 qd0 target_name controls_name kind q_target_sim", defaults=("thesis", None))
SimInputs.__doc__ = ("Everything the simulation needs, bpy-free: names, the description (dict), "
                     "scene frames (T,), simulation frames (S,) at rate_hz (Hz), W (S x 6 x N), "
                     "C (N x S), q_target (T x 3 rad or None), q0 (3,) rad, qd0 (3,) rad/s; kind: the arm's room; "
                     "q_target_sim (S x 3 rad or None): the target at the simulation frames, where r^2 is "
                     "scored when they are not the scene frames (From Motion's samples).")
SimOutput = namedtuple("SimOutput", "q r2 seconds run", defaults=(None,))
SimOutput.__doc__ = ("q (T x 3) rad at the scene frames; r2 {dof: r^2} or None; seconds (s); run (sim.resume.Run: "
                     "the rollout with its checkpoints, for the next live update).")

_MODELS = {}  # description JSON -> compiled MjModel (small cache: live updates reuse it)


def description(scene, bmap):
    """The arm description: the adapted one if the scene holds one, else built from the rig."""
    s = settings(scene).sim
    if s.adapted_desc:
        try:
            return sim_desc.validate(json.loads(s.adapted_desc))
        except ValueError as exc:
            raise SynergistError(f"scene {scene.name}: the stored adapted model is not valid JSON ({exc})") from None
    desc = armature.description_from_rig(bmap, height_m=s.height_m, mass_kg=s.mass_kg)
    if s.moment_arms == "WRAPPING":
        desc = sim_desc.with_moment_arms(desc, "wrapping")
    return desc


def model_for(desc):
    key = json.dumps(desc, sort_keys=True)
    if key not in _MODELS:
        if len(_MODELS) > 8:
            _MODELS.clear()
        _MODELS[key] = sim_model.build_model(desc)
    return _MODELS[key]


def simulation_frames(scene, frames):
    """(sim frames, rate Hz): the scene frames when the scene rate divides 1 kHz, else 100 Hz."""
    return common.simulation_frames(scene, frames, 0.001)


def muscle_rows(muscles, emap, controls_name):
    """Row of each model muscle m1..m6 in the controls object's muscle list (None: mapped to
    ``none``, no drive, as the command line's ``--muscle-map m6=none``)."""
    rows = []
    for m in sim_desc.MUSCLES:
        emg = emap[m]
        if emg is None:
            rows.append(None)
            continue
        if emg not in muscles:
            raise SynergistError(f"{controls_name}: no weights for muscle {emg!r} (mapped to {m}); "
                                 f"it has {', '.join(muscles)} (or map {m} to none: no drive)")
        rows.append(muscles.index(emg))
    return rows


def model_weights(W, rows):
    """W (T x muscles x N) -> T x 6 x N in m1..m6 order (:func:`muscle_rows`); a muscle mapped to
    none gets a zero row: no excitation (workflows.drive.model_rows does the same)."""
    W = np.asarray(W, dtype=float)
    out = np.zeros((W.shape[0], len(rows), W.shape[2]))
    for j, r in enumerate(rows):
        if r is not None:
            out[:, j, :] = W[:, r, :]
    return out


def gather(scene, rig, controls, frames, target):
    """Plain inputs (main thread): ``rig``, ``controls``, scene ``frames`` and the ``target``
    Action (or None) as addon/scene/simulate.py resolved them."""
    s = settings(scene).sim
    bmap = armature.bone_map(rig, bone_names(s), bone_axes(s))
    desc = description(scene, bmap)
    if frames.size < 2:
        raise SynergistError(f"scene {scene.name}: the frame range {scene.frame_start}-{scene.frame_end} is too short")
    sim_frames, rate = simulation_frames(scene, frames)
    muscles, W, C = ctl.sample_synergies(controls, sim_frames)
    W6 = model_weights(W, muscle_rows(muscles, emg_map(s), controls.name))
    q_target = q0 = qd0 = None
    if target is not None:
        q_target = armature.target_angles(bmap, target, frames)
        q0 = armature.target_angles(bmap, target, sim_frames[:1])[0]
        qd0 = np.zeros(3)  # at rest at the first target pose, as Adapt and the command line's --targets
        q0, qd0 = fitted_start(controls, target, sim_frames[0], rate, q0, qd0)
    q_target_sim = None
    if target is not None and sim_frames is not frames:
        q_target_sim = armature.target_angles(bmap, target, sim_frames)
    return SimInputs(rig.name, bmap.bones, bmap.axes, desc, frames, sim_frames, rate, W6, C, q_target,
                     q0, qd0, target.name if target is not None else "", controls.name, "thesis", q_target_sim)


FITTED_START_RAD = 0.35  # From Motion's low-passed start is this close to the raw first frame (about 20 deg)


def fitted_start(controls, target, frame, rate_hz, q0, qd0):
    """(q0, qd0): the initial state From Motion's forward simulation started from (its report's
    ``initial_state``) when the controls' synergies are From Motion's of this ``target`` Action at
    this first ``frame`` and rate (Hz), and the target's first frame is still within
    :data:`FITTED_START_RAD` of that state (an Action edited since is started from itself), so
    Simulate replays exactly what From Motion scored; else the given ``q0``, ``qd0`` (the
    target's first frame and rates)."""
    st = ((ctl.get_result(controls) or {}).get("motion") or {}).get("initial_state")
    if st and st.get("input") == f"action:{target.name}" and abs(st.get("frame", -1e9) - float(frame)) < 1e-6 \
            and abs(st.get("rate_hz", 0.0) - float(rate_hz)) < 1e-9 \
            and np.all(np.abs(np.asarray(st["q0_rad"], dtype=float) - q0) < FITTED_START_RAD):
        return np.asarray(st["q0_rad"], dtype=float), np.asarray(st["qd0_rad_s"], dtype=float)
    return q0, qd0


def static_inputs(inp):
    """(inputs, compiled model) that live updates keep between edits."""
    return inp, model_for(inp.desc)


def with_synergies(scene, inp, muscles, W, C):
    """``inp`` with newly sampled W (S x muscles x N) and C (live updates): rows m1..m6."""
    rows = muscle_rows(muscles, emg_map(settings(scene).sim), inp.controls_name)
    return inp._replace(W=model_weights(W, rows), C=C)


def r2_per_dof(q_sim, q_target):
    """{dof: r^2}: ``sim.thesis.simulate.r2`` (``analysis.metrics``: SS_tot about the target mean; a
    constant target DoF gives 1.0 when matched exactly, else 0.0)."""
    return sim.r2(q_sim, q_target)


def compute(inp, progress=None, model=None, previous=None, until=None):
    """Simulate ``inp`` (bpy-free). Returns a :data:`SimOutput`; raises errors.Cancelled when
    ``progress`` (a jobs.Progress) is cancelled. ``previous``: the last output of the same inputs
    but other synergies (a live update): the rollout resumes at its last checkpoint before the
    first changed excitation (``sim.resume``); the result equals a full simulation. ``until``
    (the shown frame first, MyoArm's live updates) is ignored: the whole clip takes a few ms."""
    t0 = time.perf_counter()
    progress = as_progress(progress)
    progress(0.0, "simulating")
    model = model or model_for(inp.desc)
    a = sim.activations_from_synergies(inp.W, inp.C)
    run = sim.states_resumable(model, a, rate_hz=inp.rate_hz, q0=inp.q0, qd0=inp.qd0,
                               previous=previous.run if previous is not None else None)
    q_sim = run.states[:, sim.model_info(model)["qadr"]]
    q = q_sim
    if inp.sim_frames is not inp.frames:
        q = np.column_stack([np.interp(inp.frames, inp.sim_frames, q[:, j]) for j in range(3)])
    progress(1.0, "done")
    r2 = r2_per_dof(q, inp.q_target) if inp.q_target is not None else None
    if getattr(inp, "q_target_sim", None) is not None:  # scored at the simulation samples, as From Motion
        r2 = r2_per_dof(q_sim, inp.q_target_sim)
    return SimOutput(q, r2, time.perf_counter() - t0, run)


def _rotation_paths(bone):
    return [f'pose.bones["{bone}"].{p}' for p in ("rotation_euler", "rotation_quaternion", "rotation_axis_angle")]


def _new_sim_action(rig, inp):
    """A fresh sim Action: a copy of the target (other bones keep their animation) without
    the mapped bones' rotation curves."""
    target = bpy.data.actions.get(inp.target_name) if inp.target_name else None
    return fcurves.fresh_action(common.sim_action_name(rig), rig, target,
                                [p for bone in inp.bones for p in _rotation_paths(bone)])


def apply(scene, inp, out, rebuild=True):
    """Write ``out`` into the sim Action and show it (main thread). ``rebuild`` recreates the
    Action from the target (False: only rewrite the arm keys, the live fast path)."""
    rig = bpy.data.objects[inp.rig_name]
    s = settings(scene).sim
    common.keep_target(s, inp.target_name)
    action = s.sim_action if not rebuild else None
    if action is None or action.name != common.sim_action_name(rig):
        action = _new_sim_action(rig, inp)
    bmap = armature.BoneMap(rig, inp.bones, inp.axes, "")
    target = bpy.data.actions.get(inp.target_name) if inp.target_name else None
    armature.bake_angles(bmap, action, inp.frames, out.q, swing_from=target)  # keep the mocap's swing
    s.sim_action = action
    if out.r2 is not None:
        s.r2 = [out.r2[d] for d in sim_desc.DOFS]
    s.has_result = out.r2 is not None
    s.sim_seconds = out.seconds
    common.show(rig, s, action)
    return action
