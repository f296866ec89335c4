"""Drive Arm bakes the ISB angles of the `angles` verb onto a Mixamo-like T-pose rig and the demo
rig (real bpy), measured back from the evaluated pose (world matrices), issue 11 item 5."""

import csv
import math
from pathlib import Path

import bpy
import numpy as np
import pytest

from synergist.addon.bridge import fcurves
from synergist.addon.scene import arm_pose, armature, mocap, rig as demo_rig
from synergist.sim import rig_pose as RP

from rigs import make_mixamo

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
THROW = DATA / "real-throws" / "000870_003252_74_195_002_FF_808.c3d"
REAL = DATA / "real" / "markers_analogs.c3d"

def angles_verb(path, tmp_path):
    """The `angles` verb's angles.csv, read back: (time_s, {dof: deg})."""
    from synergist.cli import main

    out = tmp_path / "angles"
    assert main(["angles", str(path), "--out", str(out)]) == 0
    with open(out / "angles.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    t = np.array([float(r["time_s"]) for r in rows])
    return t, {d: np.array([float(r[f"{d}_deg"]) if r[f"{d}_deg"] else np.nan for r in rows]) for d in RP.ISB_DOFS}


def baked_elbow(rig, frames):
    """Elbow flexion (deg) from the evaluated world matrices: the angle between the upper arm
    and forearm bones' long axes (no frame convention involved), and the ISB flexion of the
    evaluated pose through the rig's rest frames."""
    ab = armature.detect_arm(rig)
    dg = bpy.context.evaluated_depsgraph_get()
    scene = bpy.context.scene
    long_axis = []
    for f in frames:
        scene.frame_set(int(f))
        ev = rig.evaluated_get(dg)
        mw = ev.matrix_world
        u = (mw @ ev.pose.bones[ab.upper_arm].matrix).to_3x3().col[1]
        v = (mw @ ev.pose.bones[ab.forearm].matrix).to_3x3().col[1]
        long_axis.append(math.degrees(u.angle(v)))
    isb = arm_pose.measured_angles(bpy.context, rig, ab, arm_pose.rest_arm(rig, ab), frames)
    return np.array(long_axis), np.degrees(isb["elbow_flexion"]), isb


@pytest.mark.parametrize("which", ["mixamo", "demo"])
def test_drive_arm_gives_the_angles_verb_elbow_flexion(empty_scene, tmp_path, which):
    t_ref, ref = angles_verb(THROW, tmp_path)
    coll = mocap.import_c3d_markers(bpy.context, str(THROW), "ADAPT", trial="throw")
    rig = make_mixamo() if which == "mixamo" else demo_rig.create_arm_rig(
        "Demo arm", {"upper_arm": 0.3, "forearm": 0.27, "hand": 0.08}, collection=empty_scene.collection)
    if which == "mixamo":  # the user's own Action on the rig: spine keys that must survive untouched
        user = fcurves.new_action("user anim")
        fcurves.assign(rig, user)
        for i in range(4):
            fc = fcurves.ensure(user, 'pose.bones["mixamorig:Spine1"].rotation_quaternion', i, id_data=rig)
            fcurves.write_keys(fc, [1.0, 700.0], [1.0, 0.9] if i == 0 else [0.0, 0.3 if i == 1 else 0.0])
        before = fcurves.keys_fingerprint(fcurves.all_fcurves(user, rig))
    rest_kind = "T-pose" if which == "mixamo" else "arms down"
    assert rest_kind in arm_pose.rest_line(rig)
    rig_out, action = mocap.drive_arm_from_markers(bpy.context, coll, rig)
    assert rig_out == rig and fcurves.active_action(rig) == action and action.name == "throw arm"
    assert rest_kind in action["synergist_rest_pose"] and "ISB" in action["synergist_convention"]
    if which == "mixamo":
        assert fcurves.keys_fingerprint(fcurves.all_fcurves(user, rig)) == before  # the user's Action untouched
        assert fcurves.find(action, 'pose.bones["mixamorig:Spine1"].rotation_quaternion', 1, id_data=rig)
        assert not any("Left" in fc.data_path or "Spine" in fc.data_path and "Spine1" not in fc.data_path
                       for fc in fcurves.all_fcurves(action, rig))
    # 360 Hz trial on a 360 fps scene: sample k is frame 1 + k; compare every 10th frame.
    frames = 1.0 + np.arange(0, t_ref.size, 10)
    long_axis, isb, all_isb = baked_elbow(rig, frames)
    want = ref["elbow_flexion"][::10]
    ok = np.isfinite(want)
    assert ok.sum() > 60 and np.ptp(want[ok]) > 80  # the elbow really moves: 20-125 deg
    d_long = np.max(np.abs(long_axis[ok] - want[ok]))
    d_isb = np.max(np.abs(isb[ok] - want[ok]))
    print(f"{which}: max |baked - angles| elbow flexion: long axes {d_long:.3f} deg, ISB {d_isb:.3f} deg")
    assert d_long < 2.0 and d_isb < 2.0
    for dof in ("shoulder_elevation", "forearm_pronation", "wrist_flexion"):
        d = np.max(np.abs(np.degrees(all_isb[dof])[ok] - ref[dof][::10][ok]))
        assert d < 2.0, (dof, d)


def test_drive_arm_operator_on_the_upper_limb_trial(empty_scene):
    """The operator path (job protocol, synchronous in the background) on the 100 Hz trial."""
    from synergist.addon.scene import recordings
    from synergist.analysis import angles as A

    assert bpy.ops.synergist.import_mocap(filepath=str(REAL), rate_mode="ADAPT") == {"FINISHED"}
    recordings.add_recordings(bpy.context, [str(REAL)])
    s = empty_scene.synergist
    s.recordings[0].markers = next(c.name for c in bpy.data.collections if c.name.endswith(" markers"))
    rig = make_mixamo()
    s.armature = rig
    assert bpy.ops.synergist.drive_arm() == {"FINISHED"}
    action = fcurves.active_action(rig)
    assert action.name.endswith(" arm") and "T-pose" in action["synergist_rest_pose"]
    with pytest.warns(A.AngleWarning):
        ja = A.from_c3d(str(REAL))
    frames = 1.0 + np.arange(0, ja.time_s.size, 20)
    long_axis, isb, _ = baked_elbow(rig, frames)
    want = ja.deg("elbow_flexion")[::20]
    ok = np.isfinite(want)
    assert np.max(np.abs(long_axis[ok] - want[ok])) < 2.0 and np.max(np.abs(isb[ok] - want[ok])) < 2.0


def test_panels_show_the_convention_rest_pose_and_model(empty_scene):
    from layout_recorder import draw_panel
    from synergist.panels import arm_pose_panel as P

    rig = make_mixamo()
    empty_scene.synergist.armature = rig
    rec = draw_panel(P.SYNERGIST_PT_arm_angles)
    texts = [c[2].get("text", "") for c in rec.calls if c[0] == "label"]
    assert any("ISB" in t for t in texts) and any("elbow Z-X-Y" in t for t in texts)
    assert any(t.startswith("Rest pose: mixamo rig, T-pose") for t in texts), texts
    empty_scene.synergist_sim.model = "myoarm"
    rec = draw_panel(P.SYNERGIST_PT_arm_model)
    assert {"model", "muscle_paths"} <= set(rec.names("prop"))
    texts = [c[2].get("text", "") for c in rec.calls if c[0] == "label"]
    assert any("T-pose" in t for t in texts)


@pytest.mark.parametrize("kind", ["rigify", "cmu", "mixamo", "demo"])
def test_any_rig_takes_the_angles_as_blender_evaluates_them(empty_scene, kind):
    """Rigify (A-pose, bent elbows), CMU/BVH (T-pose, Euler, facing +Y), Mixamo (T-pose,
    quaternions) and the demo arm (arms down, no chest bone): random ISB angles and a moving
    clavicle, baked, read back from Blender's evaluated pose: every DoF within 0.01 deg."""
    import rigs
    from scipy.spatial.transform import Rotation

    rig = {"rigify": lambda: rigs.make_rig(rigs.RIGIFY, "Rigify"),
           "cmu": lambda: rigs.make_rig(rigs.CMU, "CMU", rotation_mode="ZXY"),
           "mixamo": make_mixamo,
           "demo": lambda: demo_rig.create_arm_rig("Demo", {"upper_arm": 0.3, "forearm": 0.27, "hand": 0.08})}[kind]()
    ab = armature.detect_arm(rig)
    want_clav = {"rigify": "shoulder.R", "cmu": "RightShoulder", "mixamo": "mixamorig:RightShoulder", "demo": ""}
    want_chest = {"rigify": "spine.003", "cmu": "Spine1", "mixamo": "mixamorig:Spine2", "demo": ""}
    assert (ab.clavicle, ab.chest) == (want_clav[kind], want_chest[kind])
    rest = arm_pose.rest_arm(rig, ab)
    assert rest.pose_kind == {"rigify": "A-pose", "cmu": "T-pose", "mixamo": "T-pose", "demo": "arms down"}[kind]
    # float64 on every Blender: bpy 5.x's mathutils hands numpy float32 (4.x float64), and the arithmetic done
    # in float32 sent From Motion's MyoArm fit elsewhere on 5.0 than on 4.2 from the same clip
    for b in rest.bones.values():
        assert b.head.dtype == np.float64 and b.tail.dtype == np.float64 and b.rest.dtype == np.float64
    rng = np.random.default_rng(3)
    n = 12
    lo = np.radians([-40, 10, -60, 5, 0, -50, -15])
    hi = np.radians([120, 150, 60, 140, 170, 50, 25])
    a = {d: rng.uniform(lo[i], hi[i], n) for i, d in enumerate(RP.ISB_DOFS)}
    D = Rotation.from_euler("XZ", rng.uniform(-0.3, 0.3, (n, 2))).as_matrix()
    local = RP.local_rotations(rest, a, clavicle=D)
    frames = 1.0 + np.arange(n)
    drv = arm_pose.driven(ab)
    action = arm_pose.new_action(rig, "test pose", list(drv.values()))
    arm_pose.bake(rig, drv, local, frames, action)
    fcurves.assign(rig, action)
    got = arm_pose.measured_angles(bpy.context, rig, ab, rest, frames)
    for d in RP.ISB_DOFS:
        err = np.degrees(np.abs(np.angle(np.exp(1j * (got[d] - a[d])))))
        assert err.max() < 0.01, (kind, d, err.max())


def test_left_handed_pitch_drives_the_left_arm(empty_scene, tmp_path):
    """The left-handed fastball (001002): its angles go onto the rig's LEFT arm (as the mirror
    image of a right arm), and match the `angles` verb's there; the right arm is not keyed."""
    left = DATA / "real-throws" / "001002_003132_72_216_001_FF_924.c3d"
    t_ref, ref = angles_verb(left, tmp_path)
    coll = mocap.import_c3d_markers(bpy.context, str(left), "ADAPT", trial="lefty")
    rig = make_mixamo()
    _, action = mocap.drive_arm_from_markers(bpy.context, coll, rig)
    assert action["synergist_side"] == "L"
    keyed = {fc.data_path.split('"')[1] for fc in fcurves.all_fcurves(action, rig)}
    assert keyed == {"mixamorig:LeftArm", "mixamorig:LeftForeArm", "mixamorig:LeftHand"}
    ab = armature.detect_arm(rig, side="L")
    rest = arm_pose.rest_arm(rig, ab, "L")
    assert rest.pose_kind == "T-pose"
    frames = 1.0 + np.arange(0, t_ref.size, 10)
    got = arm_pose.measured_angles(bpy.context, rig, ab, rest, frames)
    for dof in ("elbow_flexion", "shoulder_elevation", "shoulder_plane", "forearm_pronation"):
        want = ref[dof][::10]
        ok = np.isfinite(want)
        d = np.max(np.abs(np.degrees(got[dof])[ok] - want[ok]))
        assert d < 2.0, (dof, d)
    ok = np.isfinite(ref["elbow_flexion"][::10])
    d_long = np.max(np.abs(np.degrees(got["elbow_long_axis"])[ok] - ref["elbow_flexion"][::10][ok]))
    print(f"left: max |baked - angles| elbow flexion (long axes) {d_long:.3f} deg")
    assert d_long < 2.0


def test_import_mocap_with_drive_arm_computes_the_angles_in_the_worker(empty_scene, monkeypatch):
    """Import Mocap with "Drive arm" ticked: the ISB angles come from the job's compute step
    (mocap.load_mocap, no bpy); the apply step on the main thread only builds and bakes."""
    rig = make_mixamo()
    empty_scene.synergist.armature = rig
    progress = []
    loaded = mocap.load_mocap(mocap.MocapInputs([str(REAL)], True), lambda f, m: progress.append(f))
    out = loaded.angles[str(REAL)]
    assert out.angles is not None and out.side == "R" and out.angles["elbow_flexion"].size > 100
    assert str(REAL) in loaded.markers and progress == sorted(progress) and progress[-1] > 0.5
    monkeypatch.setattr(mocap, "drive_compute", lambda *a, **k: pytest.fail("angles computed on the main thread"))
    made = mocap.import_files(bpy.context, [str(REAL)], "ADAPT", True, rig, loaded=loaded.markers,
                              angles=loaded.angles)
    action = fcurves.active_action(rig)
    assert any(m.endswith(action.name) for _, m in made) and action.name.endswith(" arm")
    assert "T-pose" in action["synergist_rest_pose"]
