"""Simulate operator: W c(t) from the controls' F-curves -> MuJoCo arm -> ``<rig> Synergist sim``.

Thin: the work is addon/scene/simulate.py (gather on the main thread, compute in a worker via
addon/jobs.py, apply on the main thread; Esc cancels and a cancelled run changes nothing).
Also: fill the bone pickers from auto-detection, and switch the rig between target and result.
"""

import bpy
import numpy as np

from ..addon import jobs
from ..addon.props import settings
from ..addon.props.sim import set_bone_axes
from ..addon.scene import armature, simulate
from ..sim.thesis.description import DOFS
from . import common


def r2_line(r2):
    return ", ".join(f"{d} {r2[d]:.3f}" for d in DOFS)


class SYNERGIST_OT_simulate(jobs.JobOperator, bpy.types.Operator):
    """Simulate the arm from the synergies and bake the joint angles into '<rig> Synergist sim'"""

    bl_idname = "synergist.simulate"
    bl_label = "Simulate"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Simulate"

    @classmethod
    def can_run(cls, context):
        return common.has_rig(cls, context) and common.has_controls(cls, context)

    def gather(self, context):
        return simulate.gather(context.scene)

    compute = staticmethod(simulate.compute)

    def apply(self, context, inputs, result):
        action = simulate.apply(context.scene, inputs, result)
        msg = f"Simulated into {action.name} in {result.seconds * 1000:.0f} ms"
        if result.r2 is not None:
            msg += f"; r² {r2_line(result.r2)}"
        self.report({"INFO"}, msg)


class SYNERGIST_OT_detect_bones(jobs.Operator, bpy.types.Operator):
    """Fill the arm bone pickers (by name: Rigify, Mixamo, CMU, iPi, HumanIK, UE, Daz, Auto-Rig Pro; else by
    hierarchy) and each hinge's flexion axis (from the target Action's motion, else the rest geometry)"""

    bl_idname = "synergist.detect_bones"
    bl_label = "Detect Arm Bones"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return common.has_rig(cls, context)

    def run(self, context):
        s = settings(context).sim
        rig = simulate.find_rig(context.scene)
        kind, bones = armature.detect_arm_bones(rig)
        hinges, lines = detect_axes(context.scene, rig, bones)  # all found before anything is written
        s.bone_upper_arm, s.bone_forearm, s.bone_hand = bones
        set_bone_axes(s, hinges, lines)
        self.report({"INFO"}, f"Found a {kind} arm: {', '.join(bones)}; flexion axes: {'; '.join(lines)}")


def detect_axes(scene, rig, bones):
    """(three armature.HingeAxis, evidence lines) of the arm ``bones`` (upper arm, forearm, hand) of
    ``rig`` over its target Action's frame range (none: the rest geometry)."""
    arm = armature.detect_arm(rig, bones)
    other = armature.detect_arm_bones(rig, "L")[1][0] if armature.has_arm(rig, "L") else None
    action = simulate.target_action(scene, rig)
    frames = None
    if action is not None:
        lo, hi = (int(round(f)) for f in action.frame_range)
        frames = np.arange(lo, max(hi, lo + 1) + 1, dtype=float)
    hinges = armature.detect_hinge_axes(rig, arm, action, frames, other)
    return hinges, [armature.axis_line(n, h) for n, h in zip(armature.HINGES, hinges)]


class SYNERGIST_OT_show_motion(jobs.Operator, bpy.types.Operator):
    """Show the simulated motion or the target animation on the rig"""

    bl_idname = "synergist.show_motion"
    bl_label = "Show Motion"
    bl_options = {"REGISTER", "UNDO"}

    which: bpy.props.EnumProperty(items=[("SIM", "Simulation", ""), ("TARGET", "Target", "")], default="SIM")

    @classmethod
    def poll(cls, context):
        return common.has_rig(cls, context)

    def run(self, context):
        settings(context).sim.show_sim = self.which == "SIM"  # its update assigns the Action


CLASSES = (SYNERGIST_OT_simulate, SYNERGIST_OT_detect_bones, SYNERGIST_OT_show_motion)
