"""The BVH path: a BVH written by Blender's own exporter from the demo arm imports through
``mocap_import.import_bvh`` onto an armature with the same motion (real bpy); BVH / FBX imports
set the stage: the scene range follows the clip, the unit is read from the skeleton, a rate
change is reported and kept off a scene that already plays an Action (issue 18 item 2)."""

import bpy
import numpy as np
import pytest

from synergist.addon.scene import rig as demo_rig
from synergist.addon.bridge import fcurves
from synergist.demo import data as demo_data


def _bone_dirs(rig, frames):
    """World directions (frames x 3 bones x 3) of the arm bones, by evaluating the scene."""
    scene = bpy.context.scene
    out = np.zeros((len(frames), 3, 3))
    for k, f in enumerate(frames):
        scene.frame_set(int(f))
        for b, name in enumerate(demo_rig.BONES):
            pb = rig.pose.bones[name]
            v = (rig.matrix_world @ pb.tail) - (rig.matrix_world @ pb.head)
            out[k, b] = np.array(v) / v.length
    return out


def test_bvh_roundtrip_from_demo_arm(empty_scene, tmp_path):
    scene = empty_scene
    scene.render.fps = 100
    t = np.arange(60) / 100.0
    q = np.stack([0.9 * np.sin(2 * np.pi * t), 0.6 + 0.5 * np.sin(4 * np.pi * t), 0.2 * np.cos(2 * np.pi * t)], 1)
    rig = demo_rig.create_arm_rig("DemoArm", demo_data.segment_lengths())
    demo_rig.key_arm_angles(rig, fcurves.new_action("T mocap"), q)
    scene.frame_start, scene.frame_end = 1, len(t)
    for o in scene.objects:
        o.select_set(o == rig)
    bpy.context.view_layer.objects.active = rig
    path = tmp_path / "demo_arm.bvh"
    assert bpy.ops.export_anim.bvh(filepath=str(path), frame_start=1, frame_end=len(t)) == {"FINISHED"}
    text = path.read_text()
    assert "HIERARCHY" in text and "forearm.R" in text
    scene.render.fps = 24  # the importer adapts the scene rate from the file (ADAPT)
    before = set(bpy.data.objects)
    # Through the Import Mocap operator (headless), which calls mocap_import.import_bvh.
    assert bpy.ops.synergist.import_mocap(filepath=str(path), rate_mode="ADAPT", bvh_z_up=True) == {"FINISHED"}
    (imported,) = [o for o in bpy.data.objects if o not in before]
    assert imported.type == "ARMATURE" and imported != rig
    assert scene.render.fps == 100
    assert {b.name for b in imported.data.bones} >= set(demo_rig.BONES)
    frames = [1, 13, 27, 40, 58]
    a, b = _bone_dirs(rig, frames), _bone_dirs(imported, frames)
    # Same bone directions in world space at every tested frame (first two bones: the hand's
    # tail is the BVH end site).
    np.testing.assert_allclose(b[:, :2], a[:, :2], atol=2e-3)
    # Hence the same elbow angle, which the demo arm keys as q_elbow.
    elbow = np.arccos(np.clip(np.sum(b[:, 0] * b[:, 1], axis=1), -1, 1))
    np.testing.assert_allclose(elbow, np.abs(q[np.array(frames) - 1, 1]), atol=3e-3)


def test_fbx_path_imports_an_armature(empty_scene, tmp_path):
    """The FBX branch of Import Mocap: a file from Blender's FBX exporter comes back as an armature."""
    rig = demo_rig.create_arm_rig("DemoArm", demo_data.segment_lengths())
    demo_rig.key_arm_angles(rig, fcurves.new_action("T mocap"), np.full((10, 3), 0.3))
    path = tmp_path / "arm.fbx"
    assert bpy.ops.export_scene.fbx(filepath=str(path), object_types={"ARMATURE"}) == {"FINISHED"}
    before = set(bpy.data.objects)
    assert bpy.ops.synergist.import_mocap(filepath=str(path)) == {"FINISHED"}
    new = [o for o in bpy.data.objects if o not in before and o.type == "ARMATURE"]
    assert len(new) == 1 and {b.name for b in new[0].data.bones} >= set(demo_rig.BONES)


# ---------------------------------------------------------------- Import that sets the stage (issue 18 item 2)

# A throwing skeleton as BVH files write it (Y up, facing +Z, right = -X), offsets in cm:
# upper arm 30, forearm 26, hand 9; about 175 cm from the toes' end site to the head's.
BODY = (  # name, parent, offset (cm)
    ("Hips", None, (0, 0, 0)), ("Spine", "Hips", (0, 10, 0)), ("Spine1", "Spine", (0, 13, 0)),
    ("Spine2", "Spine1", (0, 14, 0)), ("Neck", "Spine2", (0, 12, 0)), ("Head", "Neck", (0, 8, 0)),
    ("RightShoulder", "Spine2", (-3, 10, 0)), ("RightArm", "RightShoulder", (-14, 0, 0)),
    ("RightForeArm", "RightArm", (-30, 0, 0)), ("RightHand", "RightForeArm", (-26, 0, 0)),
    ("LeftShoulder", "Spine2", (3, 10, 0)), ("LeftArm", "LeftShoulder", (14, 0, 0)),
    ("LeftForeArm", "LeftArm", (30, 0, 0)), ("LeftHand", "LeftForeArm", (26, 0, 0)),
    ("RightUpLeg", "Hips", (-9, -5, 0)), ("RightLeg", "RightUpLeg", (0, -45, 0)),
    ("RightFoot", "RightLeg", (0, -42, 0)),
)
END_SITES = {"Head": (0, 18, 0), "RightHand": (-9, 0, 0), "LeftHand": (9, 0, 0), "RightFoot": (0, -8, 12)}


def write_throw_bvh(path, frames=94, unit=0.01, rate_hz=60.0):
    """A BVH throw of ``frames`` frames at ``rate_hz`` with offsets and root motion in units of
    ``unit`` m (0.01: centimetres): the shoulder raises the arm and the elbow flexes 0 -> 100 ->
    20 deg about the vertical while the hips walk 0.5 m forward."""
    k = 0.01 / unit  # cm -> the file's unit
    children = {}
    for name, parent, _ in BODY:
        children.setdefault(parent, []).append(name)
    offset = {name: off for name, _, off in BODY}
    lines = ["HIERARCHY"]

    def joint(name, depth):
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET " + " ".join(f"{v * k:.6f}" for v in offset[name]))
        chans = "6 Xposition Yposition Zposition Zrotation Xrotation Yrotation" if depth == 0 else \
            "3 Zrotation Xrotation Yrotation"
        lines.append(f"{pad}  CHANNELS {chans}")
        for child in children.get(name, []):
            joint(child, depth + 1)
        if name in END_SITES:
            lines.extend([f"{pad}  End Site", f"{pad}  {{",
                          f"{pad}    OFFSET " + " ".join(f"{v * k:.6f}" for v in END_SITES[name]), f"{pad}  }}"])
        lines.append(f"{pad}}}")

    order = []

    def walk(name):
        order.append(name)
        for child in children.get(name, []):
            walk(child)

    joint("Hips", 0)
    walk("Hips")
    u = np.linspace(0.0, 1.0, frames)
    elbow = 100.0 * np.sin(np.pi * np.minimum(u * 1.4, 1.0)) + 20.0 * u
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {1.0 / rate_hz:.7f}"]
    for f in range(frames):
        row = []
        for name in order:
            if name == "Hips":
                row += [0.0, 96.0 * k, 50.0 * k * u[f], 0.0, 0.0, 0.0]
            elif name == "RightArm":
                row += [-60.0 * u[f], 0.0, 0.0]
            elif name == "RightForeArm":
                row += [0.0, 0.0, -elbow[f]]
            else:
                row += [0.0, 0.0, 0.0]
        lines.append(" ".join(f"{v:.5f}" for v in row))
    path.write_text("\n".join(lines) + "\n")
    return path


def _import_op(**props):
    """Import Mocap through the operator's own execute (job synchronous headless); its reports."""
    from ui_driver import StandIn
    from synergist.operators import import_mocap

    op = StandIn(import_mocap.SYNERGIST_OT_import_mocap, **props)
    ret = import_mocap.SYNERGIST_OT_import_mocap.execute(op, bpy.context)
    return ret, op.reports


def _upper_arm_world_m(rig):
    """The right upper arm's rest length in world space (m): matrix_world @ the bone's head and tail."""
    from synergist.addon.scene import armature

    b = rig.data.bones[armature.detect_arm_bones(rig)[1][0]]
    return (rig.matrix_world @ b.tail_local - rig.matrix_world @ b.head_local).length


def test_bvh_in_centimetres_imports_in_metres_and_sets_the_range(empty_scene, tmp_path):
    """A 94-frame centimetre BVH: the range becomes 1-94 (said in the report), the unit is read
    from the skeleton (scale 0.01: a world-space upper arm of 0.30 m), the empty scene adapts to
    the file's 60 fps (said too), and Detect Arm Bones and Simulate accept the rig."""
    from planted_controls import key_planted_controls
    from synergist.addon.scene import armature

    path = write_throw_bvh(tmp_path / "throw_cm.bvh")
    scene = empty_scene
    assert (scene.frame_start, scene.frame_end, scene.render.fps) == (1, 250, 24)
    before = set(bpy.data.objects)
    ret, reports = _import_op(filepath=str(path))
    assert ret == {"FINISHED"}
    (rig,) = [o for o in bpy.data.objects if o not in before]
    assert (scene.frame_start, scene.frame_end) == (1, 94)
    assert scene.render.fps == 60 and abs(scene.render.fps_base - 1.0) < 1e-4
    (kind, line), = reports
    assert kind == "INFO" and "\n" not in line
    assert "Scene range set to 1-94 (the clip)" in line
    assert "BVH in centimetres (detected from the skeleton's extent" in line and "import scale 0.01" in line
    assert "scene rate 24 -> 60 fps" in line
    upper = _upper_arm_world_m(rig)
    assert 0.25 <= upper <= 0.40 and abs(upper - 0.30) < 1e-3, upper
    # the root motion is scaled with the bones: 0.5 m forward over the clip
    scene.frame_set(94)
    hips = rig.matrix_world @ rig.pose.bones["Hips"].head
    scene.frame_set(1)
    hips0 = rig.matrix_world @ rig.pose.bones["Hips"].head
    assert abs((hips - hips0).length - 0.5) < 0.01
    # Detect Arm Bones and Simulate accept it
    scene.synergist.armature = rig
    assert bpy.ops.synergist.detect_bones() == {"FINISHED"}
    assert scene.synergist_sim.bone_upper_arm == "RightArm"
    W = np.abs(np.random.default_rng(0).normal(size=(6, 2)))
    C = 0.3 + 0.2 * np.sin(np.linspace(0, 3, 94))[None, :] * np.ones((2, 1))
    key_planted_controls(W, C, np.arange(0, 94, 8))
    assert bpy.ops.synergist.simulate() == {"FINISHED"}
    assert scene.synergist_sim.has_result
    assert armature.segment_lengths(armature.bone_map(rig))["forearm"] == pytest.approx(0.26, abs=1e-3)


def test_bvh_import_scale_choice_is_honoured_and_auto_is_needed(empty_scene, tmp_path):
    """Scale 1 chosen on the centimetre file: the 30 m upper arm Simulate would refuse (so the
    detection is what makes the file usable); a millimetre and a metre file are detected too."""
    from synergist.addon.scene import armature, mocap
    from synergist.addon.scene.arms.thesis import simulate as thesis_sim
    from synergist.errors import SynergistError

    notes = []
    rig = mocap.import_bvh(bpy.context, str(write_throw_bvh(tmp_path / "cm.bvh")), scale="1", notes=notes)
    assert abs(_upper_arm_world_m(rig) - 30.0) < 0.05
    assert any("import scale 1" in n and "as chosen" in n for n in notes)
    with pytest.raises(SynergistError, match=r"upper_arm length|30\.0\d* m"):  # the rig's 30 m upper arm refused
        thesis_sim.description(bpy.context.scene, armature.bone_map(rig))
    for unit, name in ((0.001, "millimetres"), (1.0, "metres")):
        notes = []
        rig = mocap.import_bvh(bpy.context, str(write_throw_bvh(tmp_path / f"{name}.bvh", unit=unit)), notes=notes)
        assert abs(_upper_arm_world_m(rig) - 0.30) < 1e-3, name
        assert any(f"BVH in {name}" in n for n in notes), notes


def test_bvh_on_a_scene_with_an_action_keeps_its_rate(empty_scene, tmp_path):
    """AUTO on a 24 fps scene whose character already plays an Action: the 60 Hz BVH is resampled
    (its 94 samples over 1.55 s land on frames 1-39), the rate stays and the report says so."""
    rig = demo_rig.create_arm_rig("Character", demo_data.segment_lengths())
    demo_rig.key_arm_angles(rig, fcurves.new_action("Character walk"), np.full((10, 3), 0.3))
    ret, reports = _import_op(filepath=str(write_throw_bvh(tmp_path / "throw.bvh")))
    assert ret == {"FINISHED"}
    scene = empty_scene
    assert scene.render.fps == 24
    line = reports[0][1]
    assert "kept 24 fps; BVH resampled from 60 Hz (choose Adapt scene rate to key every sample)" in line
    assert (scene.frame_start, scene.frame_end) == (1, 39)
    # the user's explicit choice wins
    ret, reports = _import_op(filepath=str(write_throw_bvh(tmp_path / "throw2.bvh")), rate_mode="ADAPT")
    assert ret == {"FINISHED"} and "scene rate 24 -> 60 fps" in reports[0][1]
    assert scene.render.fps == 60 and (scene.frame_start, scene.frame_end) == (1, 94)


def test_failed_bvh_import_changes_nothing(empty_scene, tmp_path):
    from synergist.addon.scene import mocap
    from synergist.errors import SynergistError

    scene = empty_scene
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nnot a skeleton\n")
    truncated = tmp_path / "truncated.bvh"
    text = write_throw_bvh(tmp_path / "ok.bvh").read_text()
    truncated.write_text(text[:text.index("MOTION")] + "MOTION\nFrames: 94\nFrame Time: 0.0166667\n1 2 3\n")
    for path in (bad, truncated):
        with pytest.raises(SynergistError, match=path.name):
            mocap.import_files(bpy.context, [str(path)])
        assert (scene.frame_start, scene.frame_end, scene.render.fps) == (1, 250, 24)
        assert not [o for o in bpy.data.objects if o.type == "ARMATURE"]


def test_fbx_in_centimetres_without_object_scale_is_scaled(empty_scene, tmp_path):
    """An FBX whose bones are 100x too long in world space (a cm rig exported at scale 1) comes
    back with its upper arm in metres (measured in world space, object scale included)."""
    path = _fbx_of_a_centimetre_arm(tmp_path / "big.fbx", np.full((30, 3), 0.3), object_scale=1.0)
    new, line = _import_fbx_at_metre_scale(path)
    assert "FBX in centimetres" in line and "Scene range set to 1-30 (the clip)" in line


def _fbx_of_a_centimetre_arm(path, q, object_scale):
    """An FBX file of the demo arm with its bones 100x (cm as if m) under ``object_scale``, keyed with ``q``."""
    big = {k: 100.0 * v for k, v in demo_data.segment_lengths().items()}
    rig = demo_rig.create_arm_rig("BigArm", big)
    rig.scale = (object_scale,) * 3
    demo_rig.key_arm_angles(rig, fcurves.new_action("T mocap"), q)
    assert bpy.ops.export_scene.fbx(filepath=str(path), object_types={"ARMATURE"}) == {"FINISHED"}
    bpy.data.objects.remove(rig)
    return path


def _import_fbx_at_metre_scale(path):
    """Import Mocap of ``path``: (the new armature, its world upper arm checked in metres, the report)."""
    before = set(bpy.data.objects)
    ret, reports = _import_op(filepath=str(path))
    assert ret == {"FINISHED"}
    (new,) = [o for o in bpy.data.objects if o not in before and o.type == "ARMATURE"]
    want = demo_data.segment_lengths()["upper_arm"]
    assert abs(_upper_arm_world_m(new) - want) < 1e-3 * want
    return new, reports[0][1]


def test_fbx_mixamo_style_object_scale_is_already_metres_and_rate_is_kept(empty_scene, tmp_path):
    """Centimetre bones under an object scale of 0.01 (Mixamo's FBX) are metres in world space:
    scale 1. Exported from a 100 fps scene and imported (Auto) beside a 50 fps character Action,
    the scene keeps 50 fps and the FBX keys are retimed onto it (30 frames at 100 fps -> 1-16)."""
    scene = empty_scene
    scene.render.fps = 100
    q = np.stack([np.linspace(0.0, 0.9, 30), np.linspace(0.2, 1.2, 30), np.zeros(30)], axis=1)
    scene.frame_start, scene.frame_end = 1, 30
    path = _fbx_of_a_centimetre_arm(tmp_path / "mixamo_like.fbx", q, object_scale=0.01)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = 50
    character = demo_rig.create_arm_rig("Character", demo_data.segment_lengths())
    demo_rig.key_arm_angles(character, fcurves.new_action("Character idle"), np.full((10, 3), 0.1))
    new, line = _import_fbx_at_metre_scale(path)
    assert "FBX in metres" in line and "import scale 1 " in line
    assert scene.render.fps == 50 and "kept 50 fps; FBX resampled from 100 Hz" in line
    assert (scene.frame_start, scene.frame_end) == (1, 16) and "Scene range set to 1-16 (the clip)" in line
    # the motion is the same at the same times: the elbow at 0.29 s (source frame 30, now 15.5)
    from synergist.addon.scene import armature

    bm = armature.bone_map(new)
    got = armature.target_angles(bm, fcurves.active_action(new), np.array([1.0, 15.5]))
    # (the FBX round trip moves the elbow's rest, so compare the motion between the two times)
    np.testing.assert_allclose(np.abs(got[1, :2] - got[0, :2]), q[-1, :2] - q[0, :2], atol=0.02)
    half = armature.target_angles(bm, fcurves.active_action(new), np.array([8.0]))  # 0.14 s: source frame 15
    assert abs(abs(half[0, 0] - got[0, 0]) - (q[14, 0] - q[0, 0])) < 0.02


@pytest.mark.parametrize("lo, hi, scale", [(0.2, 0.45, 1.0), (20.0, 45.0, 0.01), (200.0, 450.0, 0.001)])
def test_unit_from_the_upper_arm_length(lo, hi, scale):
    """An upper arm of 0.2-0.45 units is metres, 20-45 centimetres, 200-450 millimetres."""
    from synergist.addon.scene import mocap

    for length in np.linspace(lo, hi, 7):
        assert mocap.unit_scale(length, mocap.UPPER_ARM_M) == scale, length
    for height in (0.65 / scale, 1.5 / scale, 1.9 / scale):  # an arm-only rig, a whole body
        assert mocap.unit_scale(height, mocap.SKELETON_M) == scale, height
