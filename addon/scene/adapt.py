"""Muscle-parameter adaptation from the Blender scene, through the arm's room
(``arms.arm_room``: addon/scene/arms/thesis/adapt.py, Eq 4.8 on the description;
addon/scene/arms/myoarm/adapt.py, MyoArm's bounded muscle-group scalings).

:func:`gather` (main thread): the simulation inputs, then the room's (the target angles at the
simulation samples); :func:`compute` (bpy-free): the room's adaptation; :func:`apply` (main
thread): the room stores the result in the scene (so Simulate, Optimise and Export use it) with
r^2 before/after, the previous sim Action is backed up, the scene re-simulated and the room notes
its report on the new sim Action. :func:`reset` returns to the arm built from the rig (MyoArm:
the published muscles).
"""

from . import backups, simulate as simulate_scene
from .arms import arm_room
from ..props import settings


def gather(scene, dofs=None):
    """The adaptation inputs of the scene's arm (``dofs``: the thesis arm's DoF to adapt, default all)."""
    return arm_room(scene).adapt.gather(scene, simulate_scene.gather(scene), dofs)


def compute(inp, progress=None, max_iter=None):
    """Adapt (bpy-free; ``max_iter`` default 40 on the thesis arm, MyoArm's ``adapt.MAX_ITER``);
    raises errors.Cancelled when ``progress`` is cancelled."""
    return arm_room(inp).adapt.compute(inp, progress, max_iter)


def apply(scene, inp, res):
    """Store the adapted arm and re-simulate; returns the sim Action."""
    room = arm_room(inp)
    room.adapt.store(scene, inp, res)
    s = settings(scene).sim
    if s.sim_action is not None:  # the re-simulation replaces the sim Action's arm curves
        backups.stash(s.sim_action, "Adapt", "OBJECT")
    action, _ = simulate_scene.simulate_scene(scene)
    room.adapt.note(action, res)
    return action


def adapt_scene(scene, dofs=None, max_iter=None):
    """Gather, adapt and apply synchronously (headless). Returns (sim Action, AdaptResult)."""
    inp = gather(scene, dofs)
    res = compute(inp, max_iter=max_iter)
    return apply(scene, inp, res), res


def reset(scene):
    """Forget the adapted model (back to the one built from the rig; MyoArm: the published muscles)."""
    settings(scene).sim.adapted_desc = ""
    settings(scene).sim.myoarm_scalings = ""
