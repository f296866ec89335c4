"""The whole animator path on real rig conventions (issue 18 'Done when'), in real bpy.

Each test is one animator's path, pressing the sidebar's operators in order on a rig with the
measured conventions of /work/shared/data/rig-conventions (tests/blender/rigs.py): Mixamo (object
scale 0.01 rotated +90 deg about X, ``mixamorig:`` names, the forearm flexing about local -Z), iPi
(``RShoulder``/``RForearm``/``RHand``, centimetres at object scale 0.01), Rigify (flexion about local
X) and the Mixamo rig with seeded random bone rolls. The rig and its clip are built as
test_rig_conventions.py builds them (the thesis arm's own simulation of the demo's planted
synergies keyed through the rig's true hinge axes, with an off-hinge swing), the character stood
on the floor (:func:`stand`: the measured rest poses put the shoulder near z = 0, iPi's lying along
+X), then:

Detect Arm Bones -> From Motion -> Simulate -> (the scene range extended for the ball's flight)
Throw to Target at an Empty 18 m from the posed shoulder in the clip's throwing direction (where
its own throw lands, so no heading turn is needed), at z 0 and z 0.8 m.

Judged per rig: the detected hinge axes are the true ones; From Motion -> Simulate in world space
(the evaluated rig: the angle between the upper-arm and forearm bone directions, the upper arm
against the chest) r^2 >= 0.9 on shoulder and elbow against the source clip; Simulate's r^2 is
From Motion's (1e-5, float32 keys); each throw either lands the baked ball within 0.5 m of the Empty, or fails
with the miss distance in its message and leaves the scene unchanged (test_transactions'
snapshot: every Action's keys, every object, the Synergist properties, the Texts).

Each rig x step is recorded (worked, r^2 or miss, seconds) and printed as a table at the end of
the module (``pytest -s`` shows it).
"""

import json
import math
import re
import time

import bpy
import numpy as np
import pytest

from synergist.addon.props.sim import bone_axes
from synergist.addon.scene import armature, throw
from synergist.addon.scene import simulate as simulate_scene
from synergist.sim import direct

from test_rig_conventions import RIGS, _animator_path, _scene_with, _true_local
from test_throw_to_target import baked_landing
from test_transactions import assert_unchanged, scene_snapshot, settle

MIXAMO_ARM = ("mixamorig:RightArm", "mixamorig:RightForeArm", "mixamorig:RightHand")
TARGET_DISTANCE_M = 18.0
TARGET_HEIGHTS_M = (0.0, 0.8)
TAIL = 60  # frames after the clip for the ball's flight (the animator extends the scene range)
SHOULDER_HEIGHT_M = 1.45  # the standing character's right shoulder (a 1.77 m adult)
FORWARD = (0.0, -1.0, 0.0)  # Blender's front
# Simulate's r^2 against From Motion's: both score the same reduced c_i keys, Simulate through the F-curves'
# float32 keys; measured at most 1e-7 on bpy 5.0 and 5.9e-6 on 4.2 (random rolls, legacy Action API)
R2_SAME = 1e-5

TABLE = []  # (rig, step, worked, r2 / detail, seconds)


@pytest.fixture(scope="module", autouse=True)
def print_table():
    yield
    lines = ["", "animator path: rig x step", f"{'rig':14s} {'step':22s} {'worked':8s} {'seconds':>8s}  r^2 / detail"]
    for rig, step, worked, detail, seconds in TABLE:
        sec = f"{seconds:8.2f}" if seconds is not None else "       -"
        lines.append(f"{rig:14s} {step:22s} {worked:8s} {sec}  {detail}")
    print("\n".join(lines))


def _record(rig, step, worked, detail="", seconds=None):
    TABLE.append((rig, step, worked, detail, seconds))


def stand(rig, shoulder_m=SHOULDER_HEIGHT_M):
    """Stand the character on the floor as an animator's scene has it: a rig whose chest is not
    along world up (the iPi rest pose lies along +X) turned so that it is, facing -Y (Blender's
    front); then moved so that its chest is over the origin and its right shoulder (the upper
    arm's head) ``shoulder_m`` high. The bones, their rolls and the object's scale stay."""
    import mathutils

    arm = armature.detect_arm(rig)
    other = armature.detect_arm_bones(rig, "L")[1][0]
    up, right, fwd = armature.body_axes(rig, arm, other)
    if up[2] < 0.9:
        R = np.column_stack([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]) @ np.column_stack([right, fwd, up]).T
        rig.matrix_world = mathutils.Matrix(R.tolist()).to_4x4() @ rig.matrix_world
        bpy.context.view_layer.update()
    mw = rig.matrix_world
    chest = np.array(mw @ rig.data.bones[arm.chest].head_local)
    sh = np.array(mw @ rig.data.bones[arm.upper_arm].head_local)
    rig.location = np.array(rig.location) + np.array([-chest[0], -chest[1], shoulder_m - sh[2]])
    bpy.context.view_layer.update()
    up, right, fwd = armature.body_axes(rig, arm, other)
    assert up[2] > 0.99 and fwd @ np.array(FORWARD) > 0.99, (up, fwd)
    return rig


def _rig_and_truth(name):
    """(scene, rig standing (:func:`stand`), true local flexion axes (names or vectors), fps) of the
    parametrised rig."""
    if name == "random rolls":
        rolls = dict(zip(MIXAMO_ARM, np.random.default_rng(18).uniform(-math.pi, math.pi, 3)))
        scene, rig, axes = _scene_with("mixamo", rolls)
        return scene, stand(rig), [tuple(a) for a in _true_local(rig, rolls, MIXAMO_ARM, axes)], RIGS["mixamo"][1]
    scene, rig, axes = _scene_with(name)
    return scene, stand(rig), axes, RIGS[name][1]


def _aim_far_empty(scene, z):
    """An Empty "Target" ``TARGET_DISTANCE_M`` from the posed shoulder (the rig's hand in the scene)
    in the clip's throwing direction (the bearing from the shoulder of where the clip's own throw
    comes down through height ``z``: what Throw to Target turns the heading by, so no turn is
    needed), at height ``z``; the goal set to it."""
    s = scene.synergist_sim
    s.throw_goal = "PERCENT"
    inp = throw.gather(scene)
    arm, W, _ = throw.room("thesis").throw_arm(inp.sim, inp.W, 2, inp.hand)
    first = direct.original_release(arm, W, inp.sim.C, release_frame=inp.release_sample, land_z_m=z)
    sh = inp.hand.shoulder()
    ahead = np.asarray(first["landing_m"], dtype=float) - sh
    assert np.all(np.isfinite(ahead)), f"the clip's own throw never comes down through z = {z}"
    a = math.atan2(ahead[1], ahead[0])
    empty = bpy.data.objects.get("Target")
    if empty is None:
        empty = bpy.data.objects.new("Target", None)
        scene.collection.objects.link(empty)
    empty.location = (sh[0] + TARGET_DISTANCE_M * math.cos(a), sh[1] + TARGET_DISTANCE_M * math.sin(a), z)
    s.throw_goal, s.throw_target = "TARGET", empty
    bpy.context.view_layer.update()
    return empty, first, sh


def _throw_at(rig_name, z):
    """Press Throw to Target at the far Empty at height ``z``; the test's verdict (the baked ball
    within the tolerance, or the operator failing with the miss and the scene unchanged)."""
    scene = bpy.context.scene
    empty, first, sh = _aim_far_empty(scene, z)
    target = np.array(empty.location)
    settle()
    before = scene_snapshot()
    t0 = time.perf_counter()
    try:
        result = bpy.ops.synergist.throw_to_target()
    except RuntimeError as exc:
        seconds = time.perf_counter() - t0
        msg = str(exc).strip().splitlines()[-1]
        print(f"{rig_name}: throw at {TARGET_DISTANCE_M:g} m, z {z}: original release "
              f"{np.linalg.norm(first['release_velocity_m_s']):.2f} m/s lands {first['landing_m']}, -> {msg}")
        found = re.search(r"the ball lands (\d+\.\d+) m from Target \(tolerance 0\.5 m, (.*)\); nothing changed", msg)
        _record(rig_name, f"throw z {z:g}", "refused",
                f"miss {found.group(1)} m ({found.group(2)}; the clip's own "
                f"{np.linalg.norm(first['release_velocity_m_s']):.2f} m/s)" if found else msg, seconds)
        assert found, f"the failure does not give the miss distance: {msg}"
        miss = float(found.group(1))
        assert np.isfinite(miss) and miss > 0.5 and "nan" not in msg
        assert_unchanged(before, scene_snapshot())
        return "refused", miss
    seconds = time.perf_counter() - t0
    assert result == {"FINISHED"}
    rep = json.loads(scene.synergist_sim.throw_report)
    found = baked_landing(scene, bpy.data.objects[rep["ball"]], z)
    miss = float(np.linalg.norm(found[0] - target)) if found is not None else float("inf")
    _record(rig_name, f"throw z {z:g}", "landed" if miss <= 0.5 else "MISSED", f"baked miss {miss:.3f} m", seconds)
    print(f"{rig_name}: throw at {TARGET_DISTANCE_M:g} m, z {z}: landed, baked miss {miss:.3f} m, "
          f"report {rep['landing_scene_error_m']:.3f} m, {seconds:.1f} s")
    assert found is not None, "the ball does not come down inside the scene"
    assert miss <= 0.5
    # the next throw from the scene as it was: one undo step back (test_transactions checks it is one)
    assert bpy.ops.ed.undo() == {"FINISHED"}
    settle()
    assert_unchanged(before, scene_snapshot())
    return "landed", miss


@pytest.mark.parametrize("rig_name", ["mixamo", "ipi", "rigify", "random rolls"])
def test_animator_path(rig_name):
    scene, rig, true_axes, fps = _rig_and_truth(rig_name)
    times = {}
    try:
        fm, sm, world, evidence, seconds = _animator_path(scene, rig, true_axes, fps, times=times)
    except BaseException:  # the steps that finished, and the one that failed
        for step in ("detect", "from_motion", "simulate"):
            _record(rig_name, step, "yes" if step in times else "FAILED", "", times.get(step))
            if step not in times:
                break
        raise
    s = scene.synergist_sim
    # Simulate's r^2 in double, as the operator computed it (the same gather and compute: the panel's s.r2 is float32)
    out = simulate_scene.compute(simulate_scene.gather(scene))
    sim_r2 = {k: float(out.r2[k]) for k in ("shoulder", "elbow", "wrist")}
    diffs = {k: abs(sim_r2[k] - fm[k]) for k in sim_r2}
    got = (s.axis_upper_arm, s.axis_forearm, s.axis_hand)
    used = armature.bone_map(rig, None, bone_axes(s)).axes
    off = [math.degrees(math.acos(np.clip(np.asarray(used[j]) @ armature.axis_vector(t), -1.0, 1.0)))
           for j, t in enumerate(true_axes)]
    model = lambda r2: " ".join(f"{k[:2]} {v:.4f}" for k, v in r2.items())
    _record(rig_name, "detect", "yes", f"axes {' '.join(got)} ({', '.join(f'{o:.1f}' for o in off)} deg from the truth)",
            times["detect"])
    _record(rig_name, "from_motion", "yes", f"model r^2 {model(fm)}", times["from_motion"])
    _record(rig_name, "simulate", "yes", f"world r^2 sh {world['shoulder']:.4f} el {world['elbow']:.4f}; model "
            f"{model(sim_r2)}; |sim - fm| max {max(diffs.values()):.1e}", times["simulate"])
    print(f"{rig_name}: axes {evidence.replace(chr(10), ' | ')}; from motion {fm}; simulate {sim_r2} "
          f"(panel {sm}); |simulate - from motion| {diffs}; world {world}; {times}")

    # Every check of the path is collected, so that the throw runs (and is tabled) even when one fails
    failures = []

    def check(ok, what):
        if not ok:
            failures.append(what)

    # Detect Arm Bones: the true hinge axes (named ones exactly, each used axis within the snap of the truth)
    for j, t in enumerate(true_axes):
        check(off[j] <= armature.SNAP_MAX_DEG, f"{armature.HINGES[j]} axis {got[j]} is {off[j]:.1f} deg from the truth")
        if isinstance(t, str):
            check(got[j] == t, f"{armature.HINGES[j]} axis {got[j]}, the truth {t}")
    # From Motion -> Simulate in world space against the source clip
    for dof in ("shoulder", "elbow"):
        check(world[dof] >= 0.9, f"world r^2 {dof} {world[dof]:.4f} < 0.9")
    # Simulate scores what From Motion fitted: the same number (the panel shows it, in float32)
    for dof in ("shoulder", "elbow", "wrist"):
        check(abs(sim_r2[dof] - fm[dof]) <= R2_SAME, f"{dof}: Simulate r^2 {sim_r2[dof]!r} != From Motion's {fm[dof]!r}")
        check(abs(sm[dof] - sim_r2[dof]) <= 1e-6, f"{dof}: the panel's r^2 {sm[dof]!r} != Simulate's {sim_r2[dof]!r}")

    # Throw to Target: the animator gives the ball room to fly after the clip, then aims at the far Empty
    scene.frame_end += TAIL
    for z in TARGET_HEIGHTS_M:
        try:
            _throw_at(rig_name, z)
        except AssertionError as exc:
            failures.append(f"throw at z {z:g}: {exc}")
    assert not failures, "; ".join(failures)
