"""Hinge axes from the rig on real rig conventions (issue 18 items 1 and 3), in real bpy.

Rigs built with the measured conventions of /work/shared/data/rig-conventions (tests/blender/rigs.py):
Mixamo (object scale 0.01 rotated +90 deg about X, ``mixamorig:`` names, the forearm flexing about
local -Z), iPi (``RShoulder``/``RForearm``/``RHand``, centimetres), Rigify (flexion about local X),
and random bone rolls. Each is driven by a known throw (the thesis arm's own simulation of the
demo's planted synergies) keyed through the rig's true hinge axes; then the animator's path,
Detect Arm Bones -> From Motion -> Simulate, judged by the evaluated rig's world-space angles
(elbow: between the upper-arm and forearm bone directions; shoulder: the upper arm against the
chest bone) of the simulated Action against the source Action.
"""

import math
import time
from pathlib import Path

import bpy
import mathutils
import numpy as np
import pytest

import rigs
from synergist.addon.bridge import fcurves
from synergist.addon.props.sim import bone_axes
from synergist.addon.scene import armature, controls as ctl
from synergist.analysis import metrics
from synergist.errors import SynergistError
from synergist.demo import data as demo_data, targets as demo_targets

FLEXION_FORWARD = (0.0, -1.0, 0.0)  # Blender's convention: the character faces -Y


def known_throw(fps):
    """Shoulder, elbow, wrist angles (T x 3 rad) of the thesis arm's simulation of the demo's
    planted synergies (2 s at 100 Hz), resampled to ``fps``."""
    W, C = demo_data.planted_W(), demo_data.planted_C("7m", np.random.default_rng(0))
    q = demo_targets.target_angles(W, C)
    t = np.arange(q.shape[0]) / 100.0
    tt = np.arange(0.0, t[-1] + 1e-9, 1.0 / fps)
    return np.column_stack([np.interp(tt, t, q[:, j]) for j in range(3)])


def world_rest_axis(rig, bone, local):
    m = np.array(rig.matrix_world.to_3x3() @ rig.data.bones[bone].matrix_local.to_3x3())
    m /= np.linalg.norm(m, axis=0, keepdims=True)
    v = m @ np.asarray(local, dtype=float)
    return v / np.linalg.norm(v), m


def key_throw(rig, bones, axes_local, q, off_axis=0.0, name="throw"):
    """A new Action on ``rig``: ``bones`` rotated by ``q`` (T x 3 rad) about their true local flexion
    ``axes_local``, composed with a swing of ``off_axis`` rad about a local axis across it (the
    hinge decomposition must ignore it); frames 1..T. Returns the Action."""
    action = fcurves.new_action(name)
    fcurves.assign(rig, action)
    frames = 1.0 + np.arange(q.shape[0])
    for j, (bone, axis) in enumerate(zip(bones, axes_local)):
        a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        across = np.cross(a, [0.0, 1.0, 0.0])
        across = across / np.linalg.norm(across) if np.linalg.norm(across) > 1e-6 else np.array([0.0, 0.0, 1.0])
        quats = []
        still = np.ptp(q[:, j]) == 0.0  # a joint the throw does not move stays still (no swing either)
        for k, ang in enumerate(q[:, j]):  # the swing: 7 cycles over the clip, uncorrelated with the throw
            hinge = mathutils.Quaternion(mathutils.Vector(a), float(ang))
            swing = mathutils.Quaternion(mathutils.Vector(across), float(0.0 if still else off_axis * math.sin(14.0 * math.pi * k / len(q))))
            quats.append(tuple(swing @ hinge))
        mode = rig.pose.bones[bone].rotation_mode
        values = armature.quats_to_values(np.array(quats), mode)
        path, k = armature.rotation_channels(mode)
        for i in range(k):
            fc = fcurves.ensure(action, f'pose.bones["{bone}"].{path}', index=i, group=bone, id_data=rig)
            fcurves.set_key_values(fc, frames, values[:, i])
    return action


def world_angles(rig, action, chest, bones, frames):
    """(shoulder, elbow) world-space angles (T x 2 rad) of the evaluated rig playing ``action``:
    the upper arm against the chest bone, the upper arm against the forearm."""
    scene = bpy.context.scene
    fcurves.assign(rig, action)
    mw = rig.matrix_world.to_3x3()
    out = []
    for f in frames:
        scene.frame_set(int(f))
        d = {b: (mw @ rig.pose.bones[b].matrix.to_3x3() @ mathutils.Vector((0, 1, 0))).normalized()
             for b in (chest, bones[0], bones[1])}
        out.append((d[chest].angle(d[bones[0]]), d[bones[0]].angle(d[bones[1]])))
    return np.array(out)


def anatomical_axes(rig, arm):
    """The test's own flexion axes (world) of a rig at rest, from the brief's definitions: the
    shoulder raises the upper arm forward, the elbow brings the forearm forward, the wrist turns the
    hand toward the palm (palm normal from the index and pinky knuckles)."""
    fwd = np.array(FLEXION_FORWARD)
    d = [world_rest_axis(rig, b, (0, 1, 0))[0] for b in (arm.upper_arm, arm.forearm, arm.hand)]
    mw = rig.matrix_world
    s = np.array(mw @ rig.data.bones[arm.pinky].head_local) - np.array(mw @ rig.data.bones[arm.index].head_local)
    palm = np.cross(d[2], s)
    out = []
    for di, target in zip(d, (fwd, fwd, palm / np.linalg.norm(palm))):
        n = np.cross(di, target)
        out.append(n / np.linalg.norm(n))
    return out


def make_rigify():
    """Rigify's metarig A-pose (rigs.RIGIFY) with a mirrored left arm, each arm bone rolled so that
    it flexes about its local +X (Rigify's convention)."""
    table = list(rigs.RIGIFY) + [(n.replace(".R", ".L"), p.replace(".R", ".L") if ".R" in p else p,
                                  (-h[0], h[1], h[2]), (-t[0], t[1], t[2]), -r)
                                 for n, p, h, t, r in rigs.RIGIFY if n.endswith(".R") and n != "shoulder.R"]
    rig = rigs.make_rig(table, "Rigify", rotation_mode="QUATERNION")
    arm = armature.detect_arm(rig)
    axes = anatomical_axes(rig, arm)
    bpy.ops.object.mode_set(mode="EDIT")
    for bone, n in zip((arm.upper_arm, arm.forearm, arm.hand), axes):
        eb = rig.data.edit_bones[bone]
        eb.align_roll(mathutils.Vector(np.cross(n, np.array(eb.tail - eb.head) / eb.length)))
    bpy.ops.object.mode_set(mode="OBJECT")
    return rig


# rig name -> (builder, scene fps, true local flexion axes: shoulder, elbow, wrist; None: not moved)
RIGS = {
    "mixamo": (rigs.make_mixamo_real, 60, ("-Z", "-Z", "X")),
    "ipi": (lambda: metres(rigs.make_ipi_real()), 30, ("-X", "-X", "-X")),
    "rigify": (make_rigify, 100, ("X", "X", "X")),
}


def metres(rig):
    """A centimetre rig as an import at scale 0.01 leaves it (the object scaled, the bones in cm)."""
    rig.scale = (0.01, 0.01, 0.01)
    bpy.context.view_layer.update()
    return rig


def test_a_centimetre_rig_is_refused_with_the_hint(empty_scene):
    rig = rigs.make_ipi_real()
    with pytest.raises(SynergistError, match=r"upper arm RShoulder is 31.69 m long: the rig is in centimetres"):
        armature.segment_lengths(armature.bone_map(rig))
    assert armature.segment_lengths(armature.bone_map(metres(rig)))["upper_arm"] == pytest.approx(0.3169, abs=1e-4)


def _scene_with(rig_name, rolls=None):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    build, fps, axes = RIGS[rig_name]
    rig = build() if rolls is None else rigs.make_mixamo_real(rolls=rolls)
    scene = bpy.context.scene
    scene.render.fps = fps
    scene.synergist.armature = rig
    return scene, rig, axes


def detect(scene):
    assert bpy.ops.synergist.detect_bones() == {"FINISHED"}
    s = scene.synergist_sim
    return armature.detect_arm(scene.synergist.armature, (s.bone_upper_arm, s.bone_forearm, s.bone_hand))


def test_detect_finds_the_bones_and_the_axes_of_each_convention_at_rest():
    """Without motion (no Action) the axes come from the rest geometry: Mixamo's elbow -Z, its
    wrist (palm down) local X; iPi's elbow -X; Rigify's X; shown a line per hinge."""
    expect = {"mixamo": (("mixamorig:RightArm", "mixamorig:RightForeArm", "mixamorig:RightHand"), "mixamo"),
              "ipi": (("RShoulder", "RForearm", "RHand"), "ipi"),
              "rigify": (("upper_arm.R", "forearm.R", "hand.R"), "rigify")}
    for name, (bones, kind) in expect.items():
        scene, rig, axes = _scene_with(name)
        arm = detect(scene)
        s = scene.synergist_sim
        assert (arm.upper_arm, arm.forearm, arm.hand) == bones and armature.detect_arm_bones(rig)[0] == kind
        got = (s.axis_upper_arm, s.axis_forearm, s.axis_hand)
        print(name, got, s.axes_evidence.replace("\n", " | "))
        assert got[1] == axes[1], name  # the elbow: straight (Mixamo, iPi) or bent (Rigify) at rest
        if axes[2] is not None:
            assert got[2] == axes[2], name
        lines = s.axes_evidence.splitlines()
        assert len(lines) == 3 and all("geometry" in ln for ln in lines)


def test_the_simulation_panel_shows_a_line_per_hinge_and_the_user_overrides(empty_scene):
    """Detect Arm Bones' axes and evidence in the Simulation panel, a line per hinge; the enum
    still overrides (a local axis chosen by hand is what the bone map uses)."""
    from layout_recorder import draw_panel
    from synergist.panels.simulation_panel import SYNERGIST_PT_simulation

    rig = rigs.make_mixamo_real()
    empty_scene.synergist.armature = rig
    key_throw(rig, ("mixamorig:RightArm", "mixamorig:RightForeArm", "mixamorig:RightHand"),
              [armature.AXES[a] for a in RIGS["mixamo"][2]], known_throw(60))
    detect(empty_scene)
    labels = [str(c[2].get("text", "")) for c in draw_panel(SYNERGIST_PT_simulation).calls if c[0] == "label"]
    lines = [t for t in labels if t.split(" ")[0] in armature.HINGES]
    assert len(lines) == 3 and lines[1].startswith("elbow -Z (motion, share ") and "° off" in lines[1]
    s = empty_scene.synergist_sim
    s.axis_forearm = "X"
    assert armature.bone_map(rig, None, bone_axes(s)).axes[1].tolist() == [1.0, 0.0, 0.0]


def test_mixamo_names_behind_a_humanik_prefix_and_by_hierarchy_alone(empty_scene):
    """The same rig with HumanIK's Character1_ prefix, then with every bone renamed b0..bn (found
    by hierarchy and geometry: the chest branch, deeper than the hips, right = -x)."""
    rig = rigs.make_mixamo_real()
    names = [b.name for b in rig.data.bones]
    for b in rig.data.bones:
        b.name = "Character1_" + b.name.split(":")[-1]
    assert armature.detect_arm_bones(rig) == ("mixamo", ("Character1_RightArm", "Character1_RightForeArm",
                                                          "Character1_RightHand"))
    for k, b in enumerate(rig.data.bones):
        b.name = f"b{k:02d}"
    kind, found = armature.detect_arm_bones(rig)
    old = dict(zip((f"b{k:02d}" for k in range(len(names))), names))
    assert kind == "hierarchy"
    assert [old[n] for n in found] == ["mixamorig:RightArm", "mixamorig:RightForeArm", "mixamorig:RightHand"]
    assert [old[n] for n in armature.detect_arm_bones(rig, "L")[1]] == [
        "mixamorig:LeftArm", "mixamorig:LeftForeArm", "mixamorig:LeftHand"]
    arm = armature.detect_arm(rig)
    assert old[arm.chest] == "mixamorig:Spine2" and old[arm.clavicle] == "mixamorig:RightShoulder"


@pytest.mark.parametrize("name, pattern, kind", [
    ("ue", ("clavicle_r", "upperarm_r", "lowerarm_r", "hand_r", "spine_03"), "unreal"),
    ("daz", ("rCollar", "rShldrBend", "rForearmBend", "rHand", "chestUpper"), "daz"),
    ("arp", ("shoulder.r", "arm_stretch.r", "forearm_stretch.r", "hand.r", "spine_02.x"), "auto-rig pro"),
])
def test_names_of_ue_daz_and_auto_rig_pro(empty_scene, name, pattern, kind):
    rename = dict(zip(("mixamorig:RightShoulder", "mixamorig:RightArm", "mixamorig:RightForeArm",
                       "mixamorig:RightHand", "mixamorig:Spine2"), pattern))
    rename.update({k.replace("Right", "Left"): armature.left_name(v) for k, v in list(rename.items())[:4]})
    rig = rigs.make_mixamo_real(rename=rename)
    arm = armature.detect_arm(rig)
    assert arm.kind == kind and (arm.clavicle, arm.upper_arm, arm.forearm, arm.hand, arm.chest) == pattern
    assert armature.detect_arm_bones(rig, "L")[1][0] == armature.left_name(pattern[1])


def _true_local(rig, rolls, bones, mixamo_axes):
    """The Mixamo truth (local axes of the unrolled rig, mapped to world by an unrolled copy) in the
    rolled bones' local frames."""
    ref = rigs.make_mixamo_real("unrolled reference")
    out = []
    for bone, axis in zip(bones, mixamo_axes):
        world, _ = world_rest_axis(ref, bone, armature.AXES[axis])
        _, rest = world_rest_axis(rig, bone, (0, 1, 0))
        out.append(rest.T @ world)
    bpy.data.objects.remove(ref)
    return out


def test_axes_are_right_on_random_bone_rolls():
    """Property test (seeded, 20 rolls of the Mixamo arm bones): the measured axis is the true one
    (within 3 deg) and flexion-positive; the axis used is it, or its snapped local axis (within SNAP_MAX_DEG);
    with the clip not moving the elbow and wrist, the geometry gives them (within 8 deg)."""
    rng = np.random.default_rng(18)
    bones = ("mixamorig:RightArm", "mixamorig:RightForeArm", "mixamorig:RightHand")
    q = known_throw(60)
    worst = [0.0, 0.0]
    for trial in range(20):
        rolls = dict(zip(bones, rng.uniform(-math.pi, math.pi, 3)))
        scene, rig, axes = _scene_with("mixamo", rolls=rolls)
        truth = _true_local(rig, rolls, bones, RIGS["mixamo"][2])
        key_throw(rig, bones, truth, q, off_axis=0.08)
        arm = detect(scene)
        s = scene.synergist_sim
        hinges = [h for h in armature.detect_hinge_axes(rig, arm, fcurves.active_action(rig), 1.0 + np.arange(len(q)))]
        for bone, t, h, prop in zip(bones, truth, hinges, ("axis_upper_arm", "axis_forearm", "axis_hand")):
            off = math.degrees(math.acos(np.clip(h.measured @ t, -1, 1)))
            used = math.degrees(math.acos(np.clip(h.vector @ t, -1, 1)))
            worst = [max(worst[0], off), max(worst[1], used)]
            assert h.source == "motion" and off < 3.0, (trial, bone, off)
            assert used <= armature.SNAP_MAX_DEG + 1e-6, (trial, bone, used)
            assert getattr(s, prop) == h.name
            if h.name == "DETECTED":
                assert used < 3.0
        # the same rolled rig, the elbow and wrist not moved: the geometry's axes
        q_still = q.copy()
        q_still[:, 1:] = 0.0
        key_throw(rig, bones, truth, q_still, name="still")
        hinges = armature.detect_hinge_axes(rig, arm, fcurves.active_action(rig), 1.0 + np.arange(len(q)))
        for t, h in zip(truth[1:], hinges[1:]):
            # Mixamo's true -Z is 6 deg from the chest's tilted up axis that the geometry goes by
            assert h.source == "geometry" and math.degrees(math.acos(np.clip(h.measured @ t, -1, 1))) < 8.0, trial
    print(f"random rolls: worst measured {worst[0]:.2f} deg, worst used {worst[1]:.1f} deg")


def _animator_path(scene, rig, true_axes, fps, off_axis=0.1, times=None):
    """Key the known throw through ``true_axes``, Detect Arm Bones, From Motion, Simulate; returns
    (From Motion r^2, Simulate r^2, world r^2 {shoulder, elbow}, evidence, seconds); ``times`` as
    :func:`run_path`."""
    q = known_throw(fps)
    T = q.shape[0]
    arm0 = armature.detect_arm(rig)
    bones = (arm0.upper_arm, arm0.forearm, arm0.hand)
    axes_local = [armature.axis_vector(a) if a is not None else armature.axis_vector("X") for a in true_axes]
    if true_axes[2] is None:  # a joint the clip does not move (the iPi hand)
        q[:, 2] = 0.0
    source = key_throw(rig, bones, axes_local, q, off_axis=off_axis, name="source throw")
    scene.frame_start, scene.frame_end = 1, T
    return run_path(scene, rig, source, 1.0 + np.arange(T), times)


def run_path(scene, rig, source, frames, times=None):
    """Detect Arm Bones -> From Motion (N = 3, 2 restarts, refined) -> Simulate on ``source``;
    returns (From Motion r^2, Simulate r^2, world r^2 {shoulder, elbow} at ``frames``, evidence, seconds).
    ``times`` (a dict, optional) receives each step's seconds as it finishes (detect, from_motion, simulate)."""
    times = {} if times is None else times
    scene.synergist_sim.target_action = source
    ex = scene.synergist
    ex.n_mode, ex.n_fixed, ex.restarts = "FIXED", 3, 2
    scene.synergist_sim.motion_refine = True
    t0 = time.perf_counter()
    arm = detect(scene)
    times["detect"] = time.perf_counter() - t0
    assert bpy.ops.synergist.from_motion() == {"FINISHED"}
    times["from_motion"] = time.perf_counter() - t0 - times["detect"]
    m = ctl.get_result(ctl.find_controls(bpy.context))["motion"]
    assert bpy.ops.synergist.simulate() == {"FINISHED"}
    seconds = time.perf_counter() - t0
    times["simulate"] = seconds - times["detect"] - times["from_motion"]
    s = scene.synergist_sim
    r2_sim = dict(zip(("shoulder", "elbow", "wrist"), s.r2))
    bones = (arm.upper_arm, arm.forearm, arm.hand)
    src = world_angles(rig, source, arm.chest, bones, frames)
    sim = world_angles(rig, s.sim_action, arm.chest, bones, frames)
    world = dict(zip(("shoulder", "elbow"), metrics.r2(sim, src, axis=0)))
    return m["r2_sim"], r2_sim, world, s.axes_evidence, seconds


@pytest.mark.parametrize("name", ["mixamo", "ipi", "rigify", "rolled mixamo"])
def test_detect_from_motion_simulate_on_real_conventions(name):
    """The animator's path on each convention: the detected axes are the true ones, From Motion ->
    Simulate world-space r^2 >= 0.9 on shoulder and elbow, Simulate's r^2 equals From Motion's."""
    rolls = None
    if name == "rolled mixamo":
        rolls = dict(zip(("mixamorig:RightArm", "mixamorig:RightForeArm", "mixamorig:RightHand"), (0.7, -2.0, 2.9)))
    scene, rig, true_axes = _scene_with("mixamo" if rolls else name, rolls)
    fps = RIGS["mixamo" if rolls else name][1]
    if rolls:
        bones = tuple(rolls)
        true_axes = _true_local(rig, rolls, bones, true_axes)
        fm, sm, world, evidence, seconds = _animator_path(scene, rig, [tuple(a) for a in true_axes], fps)
    else:
        fm, sm, world, evidence, seconds = _animator_path(scene, rig, true_axes, fps)
    s = scene.synergist_sim
    print(f"{name}: axes {evidence.replace(chr(10), ' | ')}; from motion {fm}; simulate {sm}; world {world}; "
          f"{seconds:.1f} s")
    used = armature.bone_map(rig, None, bone_axes(s)).axes
    for j, t in enumerate(true_axes[:2]):
        tv = armature.axis_vector(t)
        assert math.degrees(math.acos(np.clip(np.asarray(used[j]) @ tv, -1, 1))) <= armature.SNAP_MAX_DEG, j
        if isinstance(t, str):
            assert (s.axis_upper_arm, s.axis_forearm)[j] == t
    # rolled mixamo's elbow (its axis the measured one, 2 deg from the truth) reached 0.891 only while the
    # keyframe refinement's Jacobian hid what raising a key of a synergy that is off does (the
    # refinement stalled on "insufficient reduction"); 0.954 since
    assert world["shoulder"] >= 0.9 and world["elbow"] >= 0.9, world
    for dof in ("shoulder", "elbow"):
        assert sm[dof] == pytest.approx(fm[dof], abs=1e-3), (dof, sm, fm)


PITCH = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real-throws" / \
    "000870_003252_74_195_002_FF_808.c3d"


@pytest.mark.parametrize("fps", [24, 360])
def test_pitch_c3d_on_mixamo_simulate_scores_what_from_motion_fitted(fps):
    """Issue 18 item 3 on a real pitch: its C3D markers baked onto the Mixamo rig (Drive Arm), then
    Detect Arm Bones -> From Motion (Auto: the rig's Action, what Simulate bakes and judges) ->
    Simulate: Simulate's r^2 is From Motion's (the same target, arm, initial state and C; before:
    0.97 / 0.95 against -19.6 / -15.0). The shared data must be there (a missing file fails)."""
    from synergist.addon.scene import mocap

    assert PITCH.is_file(), f"the shared pitch {PITCH} is not there"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = fps  # 360: the recording's own rate
    rig = rigs.make_mixamo_real()
    scene.synergist.armature = rig
    coll = mocap.import_c3d_markers(bpy.context, str(PITCH), "RESAMPLE", trial="pitch")
    _, source = mocap.drive_arm_from_markers(bpy.context, coll, rig)
    frames = np.arange(scene.frame_start, scene.frame_end + 1, dtype=float)
    fm, sm, world, evidence, seconds = run_path(scene, rig, source, frames)
    m = ctl.get_result(ctl.find_controls(bpy.context))["motion"]
    s = scene.synergist_sim
    print(f"pitch on mixamo ({scene.render.fps} fps, {frames.size} frames): axes {evidence.replace(chr(10), ' | ')}; "
          f"from motion {fm}; simulate {sm}; world {world}; {seconds:.1f} s")
    assert m["source"] == "action" and s.axis_forearm == "-Z"
    for dof in ("shoulder", "elbow", "wrist"):
        assert sm[dof] == pytest.approx(m["r2_sim"][dof], abs=1e-3), (dof, sm, m["r2_sim"])
    assert sm["elbow"] > 0.8 and world["elbow"] > 0.8
