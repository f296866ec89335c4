"""Test helper (real bpy): a pitching clip on a rig with Mixamo's real conventions for Throw to Target.

The thesis arm's planted throw (the demo's W, C and their simulated hinge angles) keyed on the
Mixamo pitch rig (``rigs.make_mixamo_real``: object scale 0.01 rotated +90 deg about X,
quaternions, ``mixamorig:`` names) about each bone's local -Z, while the body moves through the throw: the hips
translate (0.6 m along their bone, 8 cm down in its space) and the chest turns 35 deg about its
bone. So the posed hand is far from the rest-space arm the thesis model is built from."""

import bpy
import numpy as np

from synergist.addon.bridge import fcurves
from synergist.addon.scene import armature
from synergist.demo import data as demo_data
from synergist.demo import targets as demo_targets

from planted_controls import key_planted_controls
from rigs import make_mixamo_real

BONES = ("mixamorig:RightArm", "mixamorig:RightForeArm", "mixamorig:RightHand")
TAIL = 60  # frames after the clip for the ball's flight


def mixamo_pitch_scene(stride_cm=60.0, drop_cm=8.0, turn_deg=35.0, seed=0):
    """(scene, rig, controls object, target Action) at 100 fps, the scene range the clip plus
    :data:`TAIL` frames."""
    from synergist.sim.keys import reduce_keys

    W, C = demo_data.planted_W(), demo_data.planted_C("7m", np.random.default_rng(seed))
    q, T = demo_targets.target_angles(W, C), C.shape[1]  # the planted throw's hinge angles (rad)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = 100
    rig = make_mixamo_real("Pitcher")
    s = scene.synergist_sim
    s.bone_upper_arm, s.bone_forearm, s.bone_hand = BONES
    for p in ("axis_upper_arm", "axis_forearm", "axis_hand"):
        setattr(s, p, "-Z")
    scene.synergist.armature = rig
    action = fcurves.new_action("Pitch mocap")
    fcurves.assign(rig, action)
    bmap = armature.bone_map(rig, BONES, ("-Z", "-Z", "-Z"))
    frames = 1.0 + np.arange(T)
    armature.bake_angles(bmap, action, frames, q)
    u = np.clip((frames - 1) / (T - 1), 0, 1)
    ease = u * u * (3 - 2 * u)
    # the hips' location in their bone's space (cm at the object's 0.01): up the bone (y) and back
    for i, v in enumerate((0.0, 1.0, 0.0)):
        fc = fcurves.ensure(action, 'pose.bones["Hips"].location', i, group="Hips", id_data=rig)
        fcurves.write_keys(fc, frames, v * (stride_cm * ease), interpolation="LINEAR")
    fc = fcurves.ensure(action, 'pose.bones["Hips"].location', 2, group="Hips", id_data=rig)
    fcurves.write_keys(fc, frames, -drop_cm * ease, interpolation="LINEAR")
    ang = np.radians(turn_deg) * ease  # about the chest bone's own axis (Y: along the spine)
    quat = np.column_stack([np.cos(ang / 2), np.zeros(T), np.sin(ang / 2), np.zeros(T)])
    for i in range(4):
        fc = fcurves.ensure(action, 'pose.bones["mixamorig:Spine2"].rotation_quaternion', i,
                            group="mixamorig:Spine2", id_data=rig)
        fcurves.write_keys(fc, frames, quat[:, i], interpolation="LINEAR")
    obj, act = key_planted_controls(W, C, reduce_keys(frames, C, 0.01))
    scene.frame_start, scene.frame_end = 1, T + TAIL
    return scene, rig, obj, action
