"""Importing mocap (C3D markers as empties, the arm baked from markers) and EMG channel lists
from real and demo files (real bpy)."""

from pathlib import Path

import bpy
import mathutils
import numpy as np
import pytest

from synergist.addon.scene import recordings as channel_ui, mocap as mocap_import
from synergist.addon.bridge import fcurves

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real" / "markers_analogs.c3d"


def test_real_c3d_channel_list(empty_scene):
    assert channel_ui.add_recordings(bpy.context, [str(REAL)], condition="box", subject="P1") == 1
    s = empty_scene.synergist
    rec = s.recordings[0]
    assert (rec.trial, rec.condition, rec.subject) == ("markers_analogs", "box", "P1")
    ch = {c.label: c for c in s.channels}
    assert len(ch) == 38
    expected = {"Delt_ant.EMG1": "DeltA", "Delt_post.EMG3": "DeltP", "Delt_med.EMG2": "DeltM",
                "Biceps.EMG4": "Bic", "Triceps.EMG5": "TrpLg", "Trap_sup.EMG6": "TrapU",
                "Trap_inf.EMG7": "TrapL", "Gd_dors.IM EMG13": "Lasti"}
    for label, muscle in expected.items():
        assert ch[label].muscle == muscle and ch[label].include, label
    # All-zero sensors and the unlabelled voltages start excluded; nothing crashed on them.
    assert ch["Sensor 12.EMG12"].rms_v == 0.0 and not ch["Sensor 12.EMG12"].include
    assert not ch["Voltage.1"].include
    # Adding the same file again adds nothing.
    assert channel_ui.add_recordings(bpy.context, [str(REAL)]) == 0


def test_csv_and_several_demo_trials(empty_scene, demo_dataset, tmp_path):
    t = np.arange(2000) / 1000.0
    rng = np.random.default_rng(1)
    csv = tmp_path / "S02_throw_7m_03.csv"
    cols = {"time": t, "deltoid anterior": rng.normal(size=t.size), "R Biceps": rng.normal(size=t.size)}
    csv.write_text(",".join(cols) + "\n" + "\n".join(",".join(f"{cols[k][i]:.6f}" for k in cols)
                                                    for i in range(t.size)))
    files = [str(Path(demo_dataset["dir"]) / tr["file"]) for tr in demo_dataset["trials"][:3]]
    assert channel_ui.add_recordings(bpy.context, files + [str(csv)], condition="x") == 4
    s = empty_scene.synergist
    conds = [r.condition for r in s.recordings]
    assert conds == ["2m", "2m", "2m", "7m"]  # read from the file names
    muscles = {c.label: c.muscle for c in s.channels}
    assert muscles["deltoid anterior"] == "DeltA" and muscles["R Biceps"] == "Bic"
    assert muscles["WrstE"] == "WrstE"


def test_demo_markers_as_empties_adapt_and_resample(empty_scene, demo_dataset):
    tr = demo_dataset["trials"][0]
    path = str(Path(demo_dataset["dir"]) / tr["file"])
    empty_scene.render.fps = 24
    coll = mocap_import.import_c3d_markers(bpy.context, path, "ADAPT")
    assert empty_scene.render.fps == 100
    assert sorted(o.name for o in coll.objects) == sorted(f"{tr['name']}:{m}" for m in
                                                           ["RSHO", "RELB", "RWRI", "RHAND"])
    from synergist.demo import data as demo_data

    expected = demo_data.markers_from_angles(tr["angles_rad"].T)  # T x 4 x 3, m
    hand = coll.objects[f"{tr['name']}:RHAND"]
    fc = fcurves.find(fcurves.active_action(hand), "location", 0, id_data=hand)
    frames, x = fcurves.read_keys(fc)
    assert frames[0] == 1 and len(frames) == expected.shape[0]
    np.testing.assert_allclose(x, expected[:, 3, 0], atol=1e-4)
    # Resample onto a 50 fps scene: half the keys, same motion at the same times.
    empty_scene.render.fps = 50
    coll2 = mocap_import.import_c3d_markers(bpy.context, path, "RESAMPLE", trial="rs")
    assert empty_scene.render.fps == 50
    hand2 = coll2.objects["rs:RHAND"]
    fc2 = fcurves.find(fcurves.active_action(hand2), "location", 0, id_data=hand2)
    f2, x2 = fcurves.read_keys(fc2)
    assert len(f2) == 100
    np.testing.assert_allclose(x2, expected[::2, 3, 0], atol=1e-4)


def test_arm_baked_from_real_markers_follows_elbow_angle(empty_scene):
    coll = mocap_import.import_c3d_markers(bpy.context, str(REAL), "ADAPT", trial="real")
    labels, pos, rate = mocap_import.read_markers(str(REAL))
    groups = mocap_import.joint_markers(labels)
    assert [g.split(":")[-1] for g in groups["elbow"]] == ["EPICl", "EPICm"]
    assert [g.split(":")[-1] for g in groups["wrist"]] == ["STYLr", "STYLu"]
    rig, action = mocap_import.drive_arm_from_markers(bpy.context, coll)
    assert all(len(pb.constraints) == 0 for pb in rig.pose.bones)  # baked, constraints gone
    # Drive Arm bakes the ISB elbow flexion of analysis.angles (issue 11 item 5), not the
    # acromion-elbow-wrist angle of the joint centres (which reads ~10 deg RMS off on this trial)
    from synergist.analysis import angles

    with pytest.warns(angles.AngleWarning):
        marker_angle = angles.from_c3d(str(REAL)).angles["elbow_flexion"]
    frames = 1.0 + np.arange(pos.shape[0])
    eul = np.stack([fcurves.evaluate(fcurves.find(action, 'pose.bones["forearm.R"].rotation_euler', i,
                                                  id_data=rig), frames) for i in range(3)], axis=1)
    y = mathutils.Vector((0.0, 1.0, 0.0))
    bone_angle = np.array([(mathutils.Euler(e, "XYZ").to_matrix() @ y).angle(y) for e in eul])
    assert np.nanmax(marker_angle) - np.nanmin(marker_angle) > np.radians(60)  # the elbow really moves in this trial
    ok = np.isfinite(marker_angle)  # marker gaps: NaN in angles, interpolated in the bake
    rms = np.degrees(np.sqrt(np.mean((bone_angle[ok] - marker_angle[ok]) ** 2)))
    assert rms < 4.0, f"elbow angle RMS error {rms:.2f} deg"
    assert np.corrcoef(bone_angle[ok], marker_angle[ok])[0, 1] > 0.99


def test_import_mocap_operator_and_errors(empty_scene, demo_dataset, tmp_path):
    path = str(Path(demo_dataset["dir"]) / demo_dataset["trials"][0]["file"])
    # No character picked, none active: a one-line refusal naming what to pick, nothing imported.
    with pytest.raises(RuntimeError, match="pick its armature"):
        bpy.ops.synergist.import_mocap(filepath=path, drive_arm=True)
    assert not bpy.data.objects and not bpy.data.collections
    # A stick arm only when asked for.
    assert bpy.ops.synergist.import_mocap(filepath=path, drive_arm=True, new_arm=True) == {"FINISHED"}
    assert any(a.name.endswith(" arm") for a in bpy.data.actions)
    missing = str(tmp_path / "nope.c3d")
    with pytest.raises(RuntimeError, match="nope.c3d"):
        bpy.ops.synergist.import_mocap(filepath=missing)
    bad = tmp_path / "bad.c3d"
    bad.write_bytes(b"\0" * 100)
    with pytest.raises(RuntimeError, match="bad.c3d"):
        bpy.ops.synergist.import_emg(filepath=str(bad))


def test_real_emg_extraction_by_label(empty_scene):
    """The real 2 kHz recording: default channel choice (known muscles, no dead sensors) runs
    through the extraction; C is resampled to the 100 Hz mocap rate."""
    from synergist.addon.scene import controls, extract as extract_scene

    channel_ui.add_recordings(bpy.context, [str(REAL)], condition="box")
    s = empty_scene.synergist
    used = [c.muscle for c in s.channels if c.include]
    # the CLI's default choice: all 13 EMG channels (none of the 19 dead sensors or 6 voltages)
    assert set(used) == {"DeltA", "DeltM", "DeltP", "Bic", "TrpLg", "TrapU", "TrapL", "Lasti",
                         "Supra", "Infra", "Subscap", "Gd_dent", "Pec"}
    from synergist.analysis import recordings as rec_core

    with pytest.warns(rec_core.RecordingWarning):  # the same choice as the CLI's (minus dead channels)
        cli_labels, _, _, _ = rec_core.select(rec_core.load_c3d(REAL))
    assert {c.label for c in s.channels if c.include} == set(cli_labels)
    s.n_mode, s.n_fixed, s.restarts, s.character = "FIXED", 3, 2, "Real"
    empty_scene.render.fps = 100
    obj = extract_scene.extract_to_controls(bpy.context)
    assert controls.muscles_of(obj) == used and controls.n_of(obj) == 3
    (action,) = controls.trial_actions(obj)
    C, rate, _ = controls.get_dense(action)
    assert rate == 100.0 and C.shape == (3, 580)
    assert all(f"weight_{m}_3" in obj.keys() for m in used)


# ---------------------------------------------------------------- Import that sets the stage (issue 18 item 2)

THROW = REAL.parents[1] / "real-throws" / "000870_003252_74_195_002_FF_808.c3d"  # 747 frames at 360 Hz


def _run_op(cls, **props):
    """An operator's own execute (the job runs synchronously headless); (return, reports)."""
    from ui_driver import StandIn

    op = StandIn(cls, **props)
    return cls.execute(op, bpy.context), op.reports


def _character(scene, fps=60):
    """A Mixamo-like character playing its own 60 fps Action (frames 1-120)."""
    from rigs import make_mixamo

    scene.render.fps, scene.render.fps_base = fps, 1.0
    rig = make_mixamo()
    act = fcurves.new_action("Character idle")
    fcurves.assign(rig, act)
    fc = fcurves.ensure(act, 'pose.bones["mixamorig:Spine1"].rotation_quaternion', 0, id_data=rig)
    fcurves.write_keys(fc, [1.0, 120.0], [1.0, 0.95])
    return rig, act


def test_c3d_on_a_scene_with_a_60_fps_action_keeps_60_fps_and_says_so(empty_scene):
    """The 360 Hz pitch imported (Auto) beside a character's 60 fps Action: the scene stays at
    60 fps, the markers are resampled onto its frames (2.07 s -> frames 1-125), the report says
    both in one line, the character's keys are untouched."""
    from synergist.operators import import_mocap

    scene = empty_scene
    rig, act = _character(scene)
    keys = fcurves.keys_fingerprint(fcurves.all_fcurves(act, rig))
    ret, reports = _run_op(import_mocap.SYNERGIST_OT_import_mocap, filepath=str(THROW))
    assert ret == {"FINISHED"}
    assert scene.render.fps == 60 and scene.render.fps_base == 1.0
    (kind, line), = reports
    assert "kept 60 fps; markers resampled from 360 Hz (choose Adapt scene rate to key every sample)" in line
    assert "Scene range set to 1-125 (the clip)" in line and "\n" not in line
    assert (scene.frame_start, scene.frame_end) == (1, 125)
    coll = next(c for c in bpy.data.collections if c.name.endswith(" markers"))
    ob = next(iter(coll.objects))
    frames, _ = fcurves.read_keys(fcurves.find(fcurves.active_action(ob), "location", 0, id_data=ob))
    assert frames[0] == 1 and frames[-1] == 125 and len(frames) == 125
    assert fcurves.keys_fingerprint(fcurves.all_fcurves(act, rig)) == keys
    assert fcurves.active_action(rig) == act


def test_c3d_rate_rule_on_an_empty_scene_and_the_explicit_choice(empty_scene):
    """Auto on an empty scene adapts (and says so); Adapt chosen on a scene with an Action is
    honoured; Resample chosen keeps the rate without the hint."""
    scene = empty_scene
    notes = []
    mocap_import.import_c3d_markers(bpy.context, str(THROW), "AUTO", trial="a", notes=notes)
    assert scene_fps(scene) == pytest.approx(360.0) and (scene.frame_start, scene.frame_end) == (1, 747)
    assert notes == ["scene rate 24 -> 360 fps (the markers rate)", "Scene range set to 1-747 (the clip)"]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    _character(bpy.context.scene)
    notes = []
    mocap_import.import_c3d_markers(bpy.context, str(THROW), "ADAPT", trial="b", notes=notes)
    assert scene_fps(bpy.context.scene) == pytest.approx(360.0) and notes[0].startswith("scene rate 60 -> 360")
    bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = 60, 1.0
    notes = []
    mocap_import.import_c3d_markers(bpy.context, str(THROW), "RESAMPLE", trial="c", notes=notes)
    assert notes[0] == "kept 60 fps; markers resampled from 360 Hz"


def scene_fps(scene):
    return scene.render.fps / scene.render.fps_base


def test_drive_arm_with_markers_alone_onto_the_picked_character(empty_scene):
    """Markers only (no EMG recordings): Drive Arm is offered once there is a character to drive,
    bakes onto it (no new armature), and without one says what to pick (a stick arm only when
    asked for)."""
    from synergist.operators import import_mocap

    cls = import_mocap.SYNERGIST_OT_drive_arm
    scene = empty_scene
    assert not bpy.ops.synergist.drive_arm.poll()  # no markers yet
    mocap_import.import_c3d_markers(bpy.context, str(THROW), "AUTO", trial="pitch")
    assert len(scene.synergist.recordings) == 0
    assert not bpy.ops.synergist.drive_arm.poll()  # markers, but no character
    with pytest.raises(RuntimeError, match="pick its armature in Import > Armature"):
        bpy.ops.synergist.drive_arm()
    assert not [o for o in bpy.data.objects if o.type == "ARMATURE"]
    rig, act = _character(scene, fps=360)
    bpy.context.view_layer.objects.active = None
    scene.synergist.armature = rig
    assert bpy.ops.synergist.drive_arm.poll()
    n_objects = len(bpy.data.objects)
    ret, reports = _run_op(cls)
    assert ret == {"FINISHED"}, reports
    assert len(bpy.data.objects) == n_objects  # no stick armature
    baked = fcurves.active_action(rig)
    assert baked is not act and baked.name == "pitch arm" and baked["synergist_markers"] == "pitch markers"
    assert f"on {rig.name}" in reports[-1][1]
    # The active armature when none is picked.
    scene.synergist.armature = None
    other, _ = _character(scene, fps=360)
    bpy.context.view_layer.objects.active = other
    assert bpy.ops.synergist.drive_arm.poll()
    assert _run_op(cls)[0] == {"FINISHED"}
    assert fcurves.active_action(other).name.startswith("pitch arm")
    # A stick arm only when asked for.
    scene.synergist.armature = None
    bpy.context.view_layer.objects.active = None
    rigs = {o for o in bpy.data.objects if o.type == "ARMATURE"}
    ret, reports = _run_op(cls, new_arm=True)
    assert ret == {"FINISHED"}, reports
    (stick,) = {o for o in bpy.data.objects if o.type == "ARMATURE"} - rigs
    assert fcurves.active_action(stick).name.startswith("pitch arm")
