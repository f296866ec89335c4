"""Transactions in real bpy (issue 18 item 5): a failed or cancelled stage leaves the scene as it was.

:func:`scene_snapshot` records every Action's F-curve keys (data path, index, key coordinates,
handles, interpolation), every object's name / type / parent / world matrix / Action / Synergist
properties, the scene's Synergist property groups, frame range and rate, and the Texts; a failing
Throw to Target (target out of reach), a failing Optimise (its apply fails midway: the job's
rollback) and a failing or cancelled From Motion must leave it identical."""

import bpy
import numpy as np
import pytest

from synergist.addon.bridge import fcurves
from synergist.errors import SynergistError


def _bags(action):
    if not fcurves.SLOTTED:
        return [("", action.fcurves)]
    out = []
    for layer in action.layers:
        for strip in layer.strips:
            for slot in action.slots:
                bag = strip.channelbag(slot)
                if bag is not None:
                    out.append((slot.identifier, bag.fcurves))
    return out


def _keys(fc):
    kp = fc.keyframe_points
    bufs = []
    for what in ("co", "handle_left", "handle_right"):
        b = np.empty(2 * len(kp), dtype=np.float32)
        kp.foreach_get(what, b)
        bufs.append(b.tobytes())
    return (tuple(bufs), tuple(k.interpolation for k in kp))


def _rna(pg, depth=0):
    """The values of a PropertyGroup (nested groups and collections too), comparable with ==."""
    out = {}
    for p in pg.bl_rna.properties:
        name = p.identifier
        if name == "rna_type":
            continue
        v = getattr(pg, name)
        if p.type == "POINTER":
            if isinstance(v, bpy.types.ID) or v is None:
                out[name] = getattr(v, "name", None)
            elif depth < 4:
                out[name] = _rna(v, depth + 1)
        elif p.type == "COLLECTION":
            out[name] = [_rna(x, depth + 1) for x in v] if depth < 4 else len(v)
        elif p.type in ("FLOAT", "INT", "BOOLEAN") and getattr(p, "is_array", False):
            out[name] = repr(tuple(v))
        else:
            out[name] = repr(v)
    return out


def _idprops(idb):
    return {k: repr(idb[k].to_dict() if hasattr(idb[k], "to_dict") else
                    idb[k].to_list() if hasattr(idb[k], "to_list") else idb[k]) for k in idb.keys()}


def settle():
    """Bring the derived caches up to date before a snapshot: the controls' activation view (baked
    lazily by a handler on the next update, ``controls.bake_activation_view``)."""
    from synergist.addon.scene import controls

    for ob in bpy.data.objects:
        if ob.type == "EMPTY" and ob.synergist.is_controls and fcurves.active_action(ob) is not None:
            controls.bake_activation_view(ob, fcurves.active_action(ob))
    scene = bpy.context.scene
    scene.frame_set(scene.frame_current)  # animated properties at their current-frame values


def scene_snapshot(scene=None):
    """Everything a stage may write, as plain comparable data."""
    scene = scene or bpy.context.scene
    snap = {"actions": {}, "objects": {}, "texts": {}}
    for a in bpy.data.actions:
        curves = {}
        for slot, coll in _bags(a):
            for fc in coll:
                curves[(slot, fc.data_path, fc.array_index)] = _keys(fc)
        snap["actions"][a.name] = (curves, _idprops(a), a.use_fake_user)
    for ob in bpy.data.objects:
        ad = ob.animation_data
        snap["objects"][ob.name] = (ob.type, getattr(ob.parent, "name", None), ob.parent_type,
                                    np.array(ob.matrix_world).round(9).tobytes(),
                                    getattr(ad.action, "name", None) if ad else None,
                                    _rna(ob.synergist), _idprops(ob), tuple(c.name for c in ob.constraints))
    for t in bpy.data.texts:
        snap["texts"][t.name] = t.as_string()
    snap["scene"] = (scene.frame_start, scene.frame_end, scene.render.fps, scene.render.fps_base,
                     tuple(sorted(o.name for o in scene.objects)))
    for group in ("synergist", "synergist_sim", "synergist_study"):
        if hasattr(scene, group):
            snap[group] = _rna(getattr(scene, group))
    snap["data"] = {c: tuple(sorted(i.name for i in getattr(bpy.data, c)))
                    for c in ("meshes", "images", "collections", "materials")}
    return snap


def assert_unchanged(before, after):
    """Name the first difference between two :func:`scene_snapshot` results."""
    for key in before:
        if before[key] != after.get(key):
            if isinstance(before[key], dict):
                for k in set(before[key]) | set(after[key]):
                    assert before[key].get(k) == after[key].get(k), f"{key}: {k} changed"
            assert before[key] == after.get(key), f"{key} changed"
    assert before.keys() == after.keys()


def test_snapshot_sees_a_changed_key_and_property():
    from test_simulate_blender import build_demo_scene

    scene, rig, obj, mocap, q = build_demo_scene(tol=0.01)
    settle()
    before = scene_snapshot()
    assert_unchanged(before, scene_snapshot())
    fc = fcurves.all_fcurves(mocap, rig)[0]
    fc.keyframe_points[0].co[1] += 1e-3
    with pytest.raises(AssertionError, match="actions"):
        assert_unchanged(before, scene_snapshot())
    fc.keyframe_points[0].co[1] -= 1e-3
    scene.synergist_sim.throw_tolerance_m = 0.25
    with pytest.raises(AssertionError, match="synergist_sim"):
        assert_unchanged(before, scene_snapshot())


def test_failing_throw_to_target_changes_nothing():
    """The target 18 m away, out of the demo throw's reach: the operator fails with the miss
    distance (one line), and the scene is as it was (no keys rewritten, no re-bake, no backup)."""
    from synergist.addon.scene import simulate as simulate_scene
    from test_throw_to_target import far_target_scene

    scene = far_target_scene(z=0.8)
    simulate_scene.simulate_scene(scene)  # the rig shows the sim Action: gather evaluates the target meanwhile
    assert fcurves.active_action(bpy.data.objects["DemoArm"]) == scene.synergist_sim.sim_action
    settle()
    before = scene_snapshot()
    with pytest.raises(RuntimeError, match=r"Throw to Target: the ball lands \d+\.\d\d m from Target .*nothing changed"):
        bpy.ops.synergist.throw_to_target()
    assert_unchanged(before, scene_snapshot())


def test_optimise_whose_apply_fails_midway_changes_nothing(monkeypatch):
    """Optimise's apply fails after it rewrote the c_i keys and stashed a backup (the re-simulation
    refuses): the job's rollback (addon/jobs.py) returns the scene to the state before the apply."""
    from synergist.addon.scene import optimise
    from test_simulate_blender import build_demo_scene

    build_demo_scene(tol=0.01)
    s = bpy.context.scene.synergist_sim
    s.opt_max_iter = 2
    settle()
    before = scene_snapshot()

    def refuse(scene, *a, **k):
        raise SynergistError("simulate: refused for the test")

    monkeypatch.setattr(optimise.simulate_scene, "simulate_scene", refuse)
    with pytest.raises(RuntimeError, match="refused for the test"):
        bpy.ops.synergist.optimise()
    assert_unchanged(before, scene_snapshot())


def test_failing_and_cancelled_from_motion_change_nothing(monkeypatch):
    from synergist.addon.scene import from_motion
    from synergist.operators import from_motion as fm_op
    from test_simulate_blender import build_demo_scene
    from ui_driver import cancel_while_running

    build_demo_scene(tol=0.01)
    scene = bpy.context.scene
    scene.synergist_sim.motion_source = "ACTION"
    ex = scene.synergist
    ex.n_mode, ex.n_fixed = "FIXED", 9  # the thesis arm has 6 muscles
    settle()
    before = scene_snapshot()
    with pytest.raises(RuntimeError, match="N = 9: the arm has 6 muscles"):
        bpy.ops.synergist.from_motion()
    assert_unchanged(before, scene_snapshot())
    ex.n_fixed = 2
    settle()
    before = scene_snapshot()
    cancel_while_running(monkeypatch, fm_op.SYNERGIST_OT_from_motion, from_motion.compute)
    assert_unchanged(before, scene_snapshot())


def test_a_successful_stage_leaves_one_undo_step_and_a_failed_apply_rolls_back(monkeypatch):
    """Every long stage's operator registers an undo step (bl_options UNDO) and its apply is
    bracketed by the job's transaction; an apply that fails returns to the step before it."""
    from synergist.addon import jobs

    stages = ("import_mocap", "drive_arm", "import_emg", "extract", "simulate", "adapt", "from_motion", "optimise",
              "throw_to_target", "run_study")  # the stages that write the scene
    for name in stages:
        cls = getattr(bpy.types, f"SYNERGIST_OT_{name}")
        assert issubclass(cls, jobs.JobOperator) and {"REGISTER", "UNDO"} <= set(cls.bl_options), name
    bpy.ops.wm.read_factory_settings(use_empty=True)
    mark = jobs.transaction("Test")
    bpy.data.actions.new("made by a failing apply")
    bpy.context.scene.frame_end = 77
    jobs.rollback(mark)
    assert "made by a failing apply" not in bpy.data.actions and bpy.context.scene.frame_end == 250


def test_a_successful_throw_is_one_undo_step():
    """Throw to Target (through bpy.ops, as a script calls it) rewrites the keys, bakes the arm and
    the ball; one ed.undo (memfile undo, background bpy too) returns the scene to the snapshot
    before it."""
    from test_throw_to_target import far_target_scene

    far_target_scene(0.3, distance_m=1.2, bearing_deg=10.0)
    settle()
    before = scene_snapshot()
    assert bpy.ops.synergist.throw_to_target() == {"FINISHED"}
    with pytest.raises(AssertionError):
        assert_unchanged(before, scene_snapshot())
    assert bpy.ops.ed.undo() == {"FINISHED"}
    settle()
    assert_unchanged(before, scene_snapshot())
