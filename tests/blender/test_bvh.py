"""The BVH path: a BVH written by Blender's own exporter from the demo arm imports through
``mocap_import.import_bvh`` onto an armature with the same motion (real bpy)."""

import bpy
import numpy as np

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
