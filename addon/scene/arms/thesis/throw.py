"""Throw to Target on the thesis arm (addon/scene/throw.py looks this room up): the arm built
from the rig in world space, so its hand site is the hand bone's tail while the rig moves on
its hinges."""

import numpy as np


def hand_bone(sim):
    """The hand bone of the simulation inputs ``sim`` (the wrist's mapped bone)."""
    return sim.bones[2]


def throw_arm(sim, W, threads):
    """(the ``sim.direct.Throw`` of the scene's arm: its model, q0, qd0; W (6 x N) in the arm's
    muscle rows; the shift scene - model world, zero: the arm is built in the scene's world) for
    ``sim.direct.direct`` (bpy-free)."""
    from . import simulate as thesis_sim
    from .....sim import direct
    from .....sim.thesis.arm import ThesisArm

    arm = ThesisArm(thesis_sim.model_for(sim.desc), sim.desc)
    return direct.Throw(arm, sim.rate_hz, q0=sim.q0, qd0=sim.qd0, threads=threads), W, np.zeros(3)
