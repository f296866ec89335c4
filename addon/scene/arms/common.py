"""What both arm rooms share: the sim Action's name and the simulation frames of a scene."""

import numpy as np

import bpy

from ...bridge import fcurves


def sim_action_name(rig):
    """The Action Simulate bakes into: ``<rig> Synergist sim`` (the user's Actions are never written)."""
    return f"{rig.name} Synergist sim"


def simulation_frames(scene, frames, timestep_s):
    """(sim frames, rate Hz): the scene ``frames`` when the scene rate divides the physics rate
    1 / ``timestep_s``, else 100 Hz on fractional frames (interpolated back onto the scene's)."""
    fps = scene.render.fps / scene.render.fps_base
    k = 1.0 / (fps * timestep_s)
    if abs(k - round(k)) < 1e-6 and round(k) >= 1:
        return frames, fps
    n = int(np.floor((frames[-1] - frames[0]) / fps * 100.0)) + 1
    return frames[0] + np.arange(n) * fps / 100.0, 100.0


def keep_target(s, target_name):
    """Remember the target Action a bake was made against when the scene had none picked."""
    if target_name and s.target_action is None:
        s.target_action = bpy.data.actions[target_name]


def show(rig, s, action):
    """Show the sim ``action`` on ``rig`` (the panel's Simulation / Target toggle ``s.show_sim``)."""
    if s.show_sim:
        fcurves.assign(rig, action)
    elif s.target_action is not None and fcurves.active_action(rig) != s.target_action:
        fcurves.assign(rig, s.target_action)
