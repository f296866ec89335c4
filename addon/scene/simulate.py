"""Simulate the scene's character: a(t) = W c(t) from the controls object's F-curves, through
the scene's arm model, baked into the Action ``<rig> Synergist sim``.

Three steps so the UI can run the middle one in a worker thread:

- :func:`gather` (main thread, reads bpy): the rig, the controls object, the scene frames and
  the target Action, then the arm's room (``arms.arm_room``: addon/scene/arms/thesis/ or
  addon/scene/arms/myoarm/) gathers the rest (mapping, model, W(t), C, target angles);
- :func:`compute` (bpy-free, any thread): the room's simulation and r^2 per DoF;
- :func:`apply` (main thread): the room's bake into the sim Action, a copy of the target Action
  whose arm bones' rotation curves are replaced (the rest of the body keeps its animation); the
  rig shows it. The target Action itself is never modified.

:func:`simulate_scene` runs all three synchronously (headless, tests, the demo).
"""

import numpy as np

from . import armature
from .arms import arm_room, common
from .arms.thesis import simulate as thesis
from ..bridge import fcurves
from ..props.sim import bone_axes, bone_names
from ...errors import SynergistError
from ..props import settings

# The thesis arm's helpers, for their callers here (Export MJCF, the demo, From Motion, Throw):
SimInputs, SimOutput, description, model_for, simulation_frames, muscle_rows, _MODELS = (
    thesis.SimInputs, thesis.SimOutput, thesis.description, thesis.model_for, thesis.simulation_frames,
    thesis.muscle_rows, thesis._MODELS)
sim_action_name = common.sim_action_name


def find_rig(scene):
    rig = settings(scene).extract.armature
    if rig is None:
        rigs = [o for o in scene.objects if o.type == "ARMATURE"]
        if len(rigs) != 1:
            raise SynergistError(f"scene {scene.name}: pick the armature in the Synergist panel "
                                 f"({len(rigs)} armatures in the scene)")
        rig = rigs[0]
    return rig


def find_controls(scene):
    obj = settings(scene).extract.controls
    if obj is None:
        found = [o for o in scene.objects if o.type == "EMPTY" and o.synergist.is_controls]
        if len(found) != 1:
            raise SynergistError(f"scene {scene.name}: no controls object chosen ({len(found)} candidates); "
                                 "extract synergies first")
        obj = found[0]
    return obj


def bone_map(scene, rig=None):
    s = settings(scene).sim
    return armature.bone_map(rig or find_rig(scene), bone_names(s), bone_axes(s))


def target_action(scene, rig):
    """The Action to match: the scene setting, else the rig's active Action (not the sim one)."""
    s = settings(scene).sim
    if s.target_action is not None:
        return s.target_action
    act = fcurves.active_action(rig)
    if act is not None and act == s.sim_action:
        return None
    return act


def scene_frames(scene):
    return np.arange(scene.frame_start, scene.frame_end + 1, dtype=float)


def gather(scene, rig=None, controls=None):
    """Read everything :func:`compute` needs from the scene (main thread): the arm's room gathers
    its own inputs for ``rig``, ``controls``, the scene frames and the target Action."""
    rig = rig or find_rig(scene)
    controls = controls or find_controls(scene)
    return arm_room(scene).simulate.gather(scene, rig, controls, scene_frames(scene), target_action(scene, rig))


def compute(inp, progress=None, model=None, previous=None, until=None):
    """Simulate ``inp`` (bpy-free) with its arm's room; ``model``: a compiled model to reuse (live
    updates); ``previous``: the last output of the same inputs with other synergies (live
    updates: the rollout resumes where the excitations first changed, ``sim.resume``);
    ``until``: a scene frame's index, the shown frame of a live update, which a room may
    simulate up to first (the rest of its output is ``previous``'s until a later call with
    ``previous`` = this output). Raises errors.Cancelled when ``progress`` (a jobs.Progress) is
    cancelled."""
    return arm_room(inp).simulate.compute(inp, progress, model, previous, until)


def apply(scene, inp, out, rebuild=True):
    """Bake ``out`` into the sim Action and show it (main thread); returns the Action. ``rebuild``
    recreates the Action from the target (False: only rewrite the arm keys, the live fast path)."""
    return arm_room(inp).simulate.apply(scene, inp, out, rebuild)


def simulate_scene(scene, rig=None, controls=None):
    """Gather, simulate and apply synchronously. Returns (sim Action, :data:`SimOutput`)."""
    inp = gather(scene, rig, controls)
    out = compute(inp)
    return apply(scene, inp, out), out


def show(scene, which):
    """Assign the sim Action ("SIM") or the target Action ("TARGET") to the rig."""
    s = settings(scene).sim
    try:
        rig = find_rig(scene)
    except SynergistError:
        return
    act = s.sim_action if which == "SIM" else s.target_action
    if act is not None:
        fcurves.assign(rig, act)

