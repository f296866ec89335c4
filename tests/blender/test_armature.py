"""Bone mapping, the pose-angle convention and the model built from a Blender rig (real bpy)."""

import math

import bpy
import mathutils
import mujoco
import numpy as np
import pytest

from synergist.addon.scene import armature, rig as demo_rig
from synergist.addon.bridge import fcurves
from synergist.errors import SynergistError

LENGTHS = {"upper_arm": 0.29, "forearm": 0.27, "hand": 0.09}


@pytest.fixture
def empty_file():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield


def _rig(name, bone_names, roll=math.pi / 2, extra=()):
    """A three-bone arm hanging down -Z with the given names and roll (rad), plus unparented
    ``extra`` bones."""
    arm = bpy.data.armatures.new(name)
    rig = bpy.data.objects.new(name, arm)
    bpy.context.scene.collection.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    head, parent = np.array([0.0, -0.2, 1.4]), None
    for bname, seg in zip(bone_names, armature.SEGMENTS):
        eb = arm.edit_bones.new(bname)
        tail = head + [0.0, 0.0, -LENGTHS[seg]]
        eb.head, eb.tail, eb.roll = head.tolist(), tail.tolist(), roll
        if parent is not None:
            eb.parent, eb.use_connect = parent, True
        parent, head = eb, tail
    for bname in extra:
        eb = arm.edit_bones.new(bname)
        eb.head, eb.tail = (0.0, 0.2, 1.4), (0.0, 0.2, 1.1)
    bpy.ops.object.mode_set(mode="OBJECT")
    return rig


@pytest.mark.parametrize("names, kind", [
    (("upper_arm.R", "forearm.R", "hand.R"), "rigify"),
    (("DEF-upper_arm.R", "DEF-forearm.R", "DEF-hand.R"), "rigify deform"),
    (("upper_arm_fk.R", "forearm_fk.R", "hand_fk.R"), "rigify fk"),
    (("mixamorig:RightArm", "mixamorig:RightForeArm", "mixamorig:RightHand"), "mixamo"),
    (("RightArm", "RightForeArm", "RightHand"), "mixamo"),  # CMU/BVH names
])
def test_detects_right_arm_in_common_rigs(empty_file, names, kind):
    # The left arm of the same naming scheme must not be picked.
    left = [n.replace(".R", ".L").replace("Right", "Left") for n in names]
    rig = _rig("Rig", names, extra=left)
    found_kind, bones = armature.detect_arm_bones(rig)
    assert bones == names and found_kind == kind


@pytest.mark.parametrize("names, kind", [
    (("RShoulder", "RForearm", "RHand"), "ipi"),
    (("rShldrBend", "rForearmBend", "rHand"), "daz"),
    (("arm_stretch.r", "forearm_stretch.r", "hand.r"), "auto-rig pro"),
    (("c_arm_fk.r", "c_forearm_fk.r", "c_hand_fk.r"), "auto-rig pro fk"),
    (("Character1_RightArm", "Character1_RightForeArm", "Character1_RightHand"), "mixamo"),  # HumanIK
    (("upperarm_r", "lowerarm_r", "hand_r"), "unreal"),
])
def test_detects_ipi_daz_auto_rig_pro_humanik_and_ue_arms(empty_file, names, kind):
    left = [armature.left_name(n) for n in names]
    assert left != list(names)
    rig = _rig("Rig", names, extra=left)
    assert armature.detect_arm_bones(rig) == (kind, names)
    assert armature.detect_arm_bones(rig, "L") == (kind, tuple(left))


def test_manual_bones_override_and_bad_names_fail(empty_file):
    rig = _rig("Rig", ("a", "b", "c"))
    with pytest.raises(SynergistError, match="no right arm"):
        armature.detect_arm_bones(rig)
    bmap = armature.bone_map(rig, ("a", "b", "c"), ("X", "-Z", "Y"))
    assert bmap.bones == ("a", "b", "c") and bmap.kind == "manual"
    np.testing.assert_allclose(bmap.axes[1], [0, 0, -1])
    with pytest.raises(SynergistError, match="no bone 'nope'"):
        armature.bone_map(rig, ("a", "nope", "c"))


@pytest.mark.parametrize("mode", ["XYZ", "ZXY", "YZX", "QUATERNION", "AXIS_ANGLE"])
@pytest.mark.parametrize("axis", ["X", "-Z", (0.3, 0.0, 0.95)])
def test_pose_round_trip(empty_file, mode, axis):
    rig = _rig("Rig", ("upper_arm.R", "forearm.R", "hand.R"), roll=0.7)  # a rolled bone
    pb = rig.pose.bones["forearm.R"]
    pb.rotation_mode = mode
    angles = np.linspace(-3.0, 3.0, 13)
    got = []
    for ang in angles:
        armature.set_pose_angle(pb, ang, axis)
        got.append(armature.pose_angle(pb, axis))
    np.testing.assert_allclose(got, angles, atol=1e-4)
    # Swing off the hinge is ignored: q = swing (about the bone's Y) @ twist (about X).
    if mode == "QUATERNION" and axis == "X":
        pb.rotation_quaternion = mathutils.Quaternion((0, 1, 0), 0.5) @ mathutils.Quaternion((1, 0, 0), 0.8)
        assert abs(armature.pose_angle(pb, "X") - 0.8) < 1e-6


def test_angle_is_rotation_about_world_hinge_axis_of_rolled_bone(empty_file):
    """The convention's angle rotates the bone about the axis that hinge_axes_world reports."""
    rig = _rig("Rig", ("upper_arm.R", "forearm.R", "hand.R"), roll=0.7)
    bmap = armature.bone_map(rig)
    axis_w = armature.hinge_axes_world(bmap)[0]
    # With roll 0.7 rad the local X axis is not world -Y.
    assert abs(abs(axis_w[1]) - 1) > 0.05
    pb = rig.pose.bones["upper_arm.R"]
    pb.rotation_mode = "YXZ"
    armature.set_pose_angle(pb, 0.9, "X")
    bpy.context.view_layer.update()
    bone = rig.data.bones["upper_arm.R"]
    rest_dir = np.array(bone.tail_local - bone.head_local)
    expected = np.array(mathutils.Matrix.Rotation(0.9, 3, mathutils.Vector(axis_w)) @ mathutils.Vector(rest_dir))
    np.testing.assert_allclose(np.array(pb.tail - pb.head), expected, atol=1e-5)


def test_demo_rig_flexion_moves_hand_forward_about_minus_y(empty_file):
    rig = demo_rig.create_arm_rig("DemoArm", LENGTHS)
    bmap = armature.bone_map(rig)
    np.testing.assert_allclose(armature.hinge_axes_world(bmap), [[0, -1, 0]] * 3, atol=1e-6)
    armature.set_pose_angle(rig.pose.bones["upper_arm.R"], 0.5)
    bpy.context.view_layer.update()
    d = np.array(rig.pose.bones["upper_arm.R"].tail - rig.pose.bones["upper_arm.R"].head)
    np.testing.assert_allclose(d / np.linalg.norm(d), [math.sin(0.5), 0, -math.cos(0.5)], atol=1e-6)


def test_target_angles_and_bake_round_trip_through_an_action(empty_file):
    rig = demo_rig.create_arm_rig("DemoArm", LENGTHS)
    rig.pose.bones["forearm.R"].rotation_mode = "QUATERNION"
    bmap = armature.bone_map(rig)
    frames = np.arange(1.0, 41.0)
    q = np.column_stack([np.linspace(0, 2.5, 40), np.sin(frames / 7), np.linspace(-1, 1, 40)])
    action = fcurves.new_action("bake")
    fcurves.assign(rig, action)
    armature.bake_angles(bmap, action, frames, q)
    assert fcurves.find(action, 'pose.bones["forearm.R"].rotation_quaternion', 3, id_data=rig) is not None
    np.testing.assert_allclose(armature.target_angles(bmap, action, frames), q, atol=1e-4)
    np.testing.assert_array_equal(armature.keyed_frames(bmap, action), frames)
    # The baked pose, evaluated by Blender, shows the same angle.
    bpy.context.scene.frame_set(20)
    assert abs(armature.pose_angle(rig.pose.bones["upper_arm.R"]) - q[19, 0]) < 1e-4


def test_model_from_rig_lengths_and_static_forces_at_rest(empty_file):
    """Segment lengths of the MuJoCo model equal the bones; at the rest angles, fully active,
    each muscle's static force is F0 (normalised length l_mr / l_o = 1, isometric)."""
    from synergist.sim.thesis import model as sim_model

    rig = demo_rig.create_arm_rig("DemoArm", LENGTHS)
    rig.scale = (1.1, 1.1, 1.1)  # world lengths count
    bpy.context.view_layer.update()
    bmap = armature.bone_map(rig)
    desc = armature.description_from_rig(bmap, height_m=1.80, mass_kg=80.0)
    for seg in desc["segments"]:
        assert seg["length_m"] == pytest.approx(1.1 * LENGTHS[seg["name"]], rel=1e-5)
    assert desc["segments"][0]["mass_kg"] == pytest.approx(0.0271 * 80.0)
    model = sim_model.build_model(desc)
    data = mujoco.MjData(model)
    # Body offsets along the chain are the bone lengths.
    lengths = []
    for seg in ("forearm", "hand"):
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, seg)
        lengths.append(np.linalg.norm(model.body_pos[bid]))
    np.testing.assert_allclose(lengths, [1.1 * LENGTHS["upper_arm"], 1.1 * LENGTHS["forearm"]], rtol=1e-5)
    for j, d in enumerate(desc["dofs"]):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, d["name"])
        data.qpos[model.jnt_qposadr[jid]] = d["rest_angle_rad"]
    data.act[:] = 1.0
    data.ctrl[:] = 1.0
    mujoco.mj_forward(model, data)
    for m in desc["muscles"]:
        aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, m["name"])
        # A muscle pulls: MuJoCo's actuator force is negative tension.
        assert -data.actuator_force[aid] == pytest.approx(m["F0_N"], rel=1e-3)
        # Musculotendon length at rest corresponds to l = l_mr / l_o = 1.
        q_r = next(d["rest_angle_rad"] for d in desc["dofs"] if d["name"] == m["dof"])
        assert data.actuator_length[aid] == pytest.approx(-m["r_m"] * q_r, abs=1e-9)
