"""Simulate operator: W c(t) from the controls' F-curves -> MuJoCo arm -> ``<rig> Synergist sim``.

Thin: the work is addon/simulate_scene.py (gather on the main thread, compute in a worker via
addon/jobs.py, apply on the main thread; Esc cancels and a cancelled run changes nothing).
Also: fill the bone pickers from auto-detection, and switch the rig between target and result.
"""

import bpy

from ..addon import armature, jobs, simulate_scene
from ..errors import SynergistError
from ..sim.description import DOFS


def r2_line(r2):
    return ", ".join(f"{d} {r2[d]:.3f}" for d in DOFS)


class SYNERGIST_OT_simulate(jobs.JobOperator, bpy.types.Operator):
    """Simulate the arm from the synergies and bake the joint angles into '<rig> Synergist sim'"""

    bl_idname = "synergist.simulate"
    bl_label = "Simulate"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Simulate"

    def prepare(self, context):
        self._inputs = inp = simulate_scene.gather(context.scene)

        def fn(progress, cancelled):
            progress(0.0, "simulating")
            return simulate_scene.compute(inp, progress=progress, cancelled=cancelled)

        return fn

    def apply(self, context, result):
        if result is None:
            return {"CANCELLED"}
        action = simulate_scene.apply(context.scene, self._inputs, result)
        msg = f"Simulated into {action.name} in {result.seconds * 1000:.0f} ms"
        if result.r2 is not None:
            msg += f"; r² {r2_line(result.r2)}"
        self.report({"INFO"}, msg)
        return {"FINISHED"}


class SYNERGIST_OT_detect_bones(bpy.types.Operator):
    """Fill the arm bone pickers from the rig's bone names (Rigify, Mixamo, BVH, demo arm)"""

    bl_idname = "synergist.detect_bones"
    bl_label = "Detect Arm Bones"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        s = context.scene.synergist_sim
        try:
            kind, bones = armature.detect_arm_bones(simulate_scene.find_rig(context.scene))
        except SynergistError as exc:
            self.report({"ERROR"}, jobs.error_line(exc))
            return {"CANCELLED"}
        s.bone_upper_arm, s.bone_forearm, s.bone_hand = bones
        self.report({"INFO"}, f"Found a {kind} arm: {', '.join(bones)}")
        return {"FINISHED"}


class SYNERGIST_OT_show_motion(bpy.types.Operator):
    """Show the simulated motion or the target animation on the rig"""

    bl_idname = "synergist.show_motion"
    bl_label = "Show Motion"
    bl_options = {"REGISTER", "UNDO"}

    which: bpy.props.EnumProperty(items=[("SIM", "Simulation", ""), ("TARGET", "Target", "")], default="SIM")

    def execute(self, context):
        context.scene.synergist_sim.show_sim = self.which == "SIM"  # its update assigns the Action
        return {"FINISHED"}


CLASSES = (SYNERGIST_OT_simulate, SYNERGIST_OT_detect_bones, SYNERGIST_OT_show_motion)
