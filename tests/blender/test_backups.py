"""Nothing the user made is lost (issue 10 item 5), in real bpy: every operation that replaces
curves stashes them first as a new backup Action (fake user, named with the operation and
time, newest first, a count limit that removes only Synergist backups); Restore puts any
backup back exactly; re-extraction keeps every trial Action whose curves differ in anything
from what Synergist wrote."""

from types import SimpleNamespace

import bpy
import numpy as np
import pytest

from synergist.addon.bridge import fcurves
from synergist.operators import backups as restore_op
from synergist.addon.props import preferences
from synergist.addon.scene import backups, controls, extract, optimise
from synergist.errors import SynergistError

_FLOATS = ("co", "handle_left", "handle_right", "back", "amplitude", "period")
_OTHER = ("interpolation", "easing", "handle_left_type", "handle_right_type", "type", "extrapolation",
          "auto_smoothing", "mute", "modifiers", "group")


def state(obj, action):
    """Every synergy and weight curve of ``action`` as bridge Curves, by (path, index)."""
    return {(fc.data_path, fc.array_index): fcurves.read_curve(fc) for fc in fcurves.all_fcurves(action, obj)
            if fc.data_path.startswith(('["synergy_', '["weight_'))}


def assert_exact(a, b):
    """Equal to the bit: every key value and handle, every enum, extrapolation, modifiers.
    Returns the number of keys compared."""
    assert a.keys() == b.keys()
    keys = 0
    for k in a:
        for attr in _FLOATS:
            np.testing.assert_array_equal(getattr(a[k], attr), getattr(b[k], attr), err_msg=f"{k} {attr}")
        for attr in _OTHER:
            assert getattr(a[k], attr) == getattr(b[k], attr), f"{k} {attr}"
        keys += len(a[k])
    return keys


# ------------------------------------------------------------------ stash, limit, restore


@pytest.fixture
def keyed(empty_scene):
    ob = bpy.data.objects.new("Char Synergist", None)
    empty_scene.collection.objects.link(ob)
    ob["synergy_1"] = 0.0
    action = fcurves.new_action("T1 [7m] synergies")
    fcurves.assign(ob, action)
    fc = fcurves.ensure(action, '["synergy_1"]', group="Synergies", id_data=ob)
    fcurves.write_keys(fc, [1, 10, 20], [0.0, 1.0, 0.25])
    return ob, action, fc


def test_stash_is_a_named_fake_user_copy_newest_first(keyed):
    ob, action, fc = keyed
    before = state(ob, action)
    b1 = backups.stash(action, "Optimise", ob.id_type)
    fcurves.write_keys(fc, [1, 5], [0.5, 0.5])
    b2 = backups.stash(action, "Re-extract", ob.id_type)
    assert b1.use_fake_user and b2.use_fake_user
    assert b1.name.startswith("T1 [7m] synergies | Optimise 20") and " | Re-extract " in b2.name
    assert backups.backups(action.name) == [b2, b1] and backups.backups() == [b2, b1]
    assert backups.info(b1)["of"] == action.name and backups.info(b2)["seq"] > backups.info(b1)["seq"]
    assert_exact(before, state(ob, b1))
    assert controls.TRIAL_KEY not in b1.keys()  # a backup is never taken for a trial Action
    with pytest.raises(SynergistError, match="is a backup itself"):
        backups.stash(b1, "Optimise")


def test_limit_removes_only_older_synergist_backups(keyed, monkeypatch):
    ob, action, fc = keyed
    assert preferences.SynergistPreferences.bl_rna.properties["backup_limit"].default == 10
    assert backups.limit() == 10  # not enabled as an add-on here: the preference's default
    look_alike = fcurves.new_action("T1 [7m] synergies | Optimise 2000-01-01 00:00:00")  # the user's own
    other = fcurves.new_action("T2 synergies")
    other_backup = backups.stash(other, "Optimise")
    made = [backups.stash(action, "Optimise", ob.id_type) for _ in range(12)]
    kept = backups.backups(action.name)
    assert len(kept) == 10 and kept == made[::-1][:10]
    assert bpy.data.actions.get(look_alike.name) is look_alike and other_backup in backups.backups(other.name)
    monkeypatch.setattr(preferences, "get", lambda context=None: SimpleNamespace(backup_limit=3))
    backups.stash(action, "Optimise", ob.id_type)
    assert len(backups.backups(action.name)) == 3 and backups.backups(other.name) == [other_backup]
    assert bpy.data.actions.get(look_alike.name) is look_alike


def _fill_limit(action, ob, n=12, operation="Optimise"):
    """``n`` more stashes; their seq numbers (names repeat within a second once one is removed)."""
    return [backups.info(backups.stash(action, operation, ob.id_type))["seq"] for _ in range(n)]


def _seqs():
    return {int(a[backups.BACKUP_KEY]["seq"]) for a in bpy.data.actions if backups.BACKUP_KEY in a.keys()}


def test_a_duplicate_of_a_backup_is_the_users_and_never_pruned(keyed):
    """Key-loss path 1: Blender's duplicate of a backup keeps the backup record; the limit used
    to delete that copy. The copy is the user's own Action now (not listed, never pruned)."""
    ob, action, fc = keyed
    first = backups.stash(action, "Optimise", ob.id_type)
    first_name, first_seq = first.name, backups.info(first)["seq"]
    mine = first.copy()  # what Shift+D / "Duplicate Action" does: the custom properties come along
    assert backups.BACKUP_KEY in mine.keys() and mine.name != first_name
    assert not backups.is_backup(mine) and mine not in backups.backups(action.name)
    _fill_limit(action, ob)
    assert mine.name in {a.name for a in bpy.data.actions} and mine[backups.BACKUP_KEY]["name"] == first_name
    holders = [a.name for a in bpy.data.actions
               if backups.BACKUP_KEY in a.keys() and int(a[backups.BACKUP_KEY]["seq"]) == first_seq]
    assert holders == [mine.name]  # the pristine original went; only the user's copy holds its record


def test_a_backup_the_user_edited_is_never_pruned(keyed):
    """Key-loss path 2: a backup edited in place (its keys moved by hand) is the user's work."""
    ob, action, fc = keyed
    edited = backups.stash(action, "Optimise", ob.id_type)
    edited_name = edited.name
    assert backups.pristine(edited)
    efc = next(iter(fcurves.all_fcurves(edited, ob)))
    fcurves.write_keys(efc, [1, 10, 20], [0.0, 0.7, 0.25])  # the user's hand edit in the backup
    assert not backups.pristine(edited) and backups.is_backup(edited)  # still offered by Restore
    seqs = _fill_limit(action, ob)
    assert bpy.data.actions.get(edited_name) is edited
    assert len([a for a in backups.backups(action.name) if backups.pristine(a)]) == 10
    assert seqs[0] not in _seqs() and seqs[-1] in _seqs()


def test_a_pruned_hand_edit_is_said_in_one_line_with_how_to_keep_it(keyed, capsys):
    """Key-loss path 3: a hand edit that an operation replaced lives on only in its backup; after
    the limit's worth of curve-replacing operations (e.g. Reduce Keys x10) that backup goes, and
    the user is told which backups went and how to keep one (before: removed without a word)."""
    ob, action, fc = keyed
    fcurves.write_keys(fc, [1, 10, 20], [0.0, 0.9, 0.25])  # the hand edit
    hand = backups.stash(action, "Optimise", ob.id_type).name  # Optimise replaces it: the edit is in `hand`
    fcurves.write_keys(fc, [1, 10, 20], [0.0, 0.5, 0.25])
    for _ in range(10):
        backups.stash(action, "Reduce Keys", ob.id_type)
    assert hand not in {a.name for a in bpy.data.actions} and backups.last_pruned == [hand]
    line = backups.prune_notice(action.name, backups.last_pruned, backups.limit())
    assert "\n" not in line and hand in line and "duplicate or edit a backup to keep it" in line
    assert f"Synergist: {line}" in capsys.readouterr().out
    # and the way out works: a duplicate made before the limit is reached stays
    fcurves.write_keys(fc, [1, 10, 20], [0.0, 0.8, 0.25])
    hand2 = backups.stash(action, "Optimise", ob.id_type)
    kept = hand2.copy()
    for _ in range(10):
        backups.stash(action, "Reduce Keys", ob.id_type)
    assert bpy.data.actions.get(kept.name) is kept
    assert next(iter(fcurves.all_fcurves(kept, ob))).keyframe_points[1].co[1] == pytest.approx(0.8, abs=1e-6)


def test_restore_stashes_first_and_survives_save_and_reload(keyed, tmp_path):
    ob, action, fc = keyed
    original = state(ob, action)
    fc.modifiers.new("NOISE").strength = 0.5  # something to lose
    fc.extrapolation = "LINEAR"
    b1 = backups.stash(action, "Optimise", ob.id_type)
    edited = state(ob, action)
    fcurves.write_keys(fc, [3, 4], [0.1, 0.9], interpolation="LINEAR")
    ob["synergy_2"] = 0.0
    fcurves.ensure(action, '["synergy_2"]', id_data=ob)  # a curve added after the stash
    path = str(tmp_path / "b.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False)
    ob, action = bpy.data.objects["Char Synergist"], bpy.data.actions["T1 [7m] synergies"]
    later = state(ob, action)
    (b1,) = backups.backups(action.name)
    assert [i[0] for i in restore_op._backup_items(None, bpy.context)] == [b1.name]
    assert bpy.ops.synergist.restore_backup(backup=b1.name) == {"FINISHED"}
    assert_exact(edited, state(ob, action))
    assert fcurves.find(action, '["synergy_2"]', id_data=ob) is None
    newest = backups.backups(action.name)
    assert len(newest) == 2 and backups.info(newest[0])["operation"] == "Restore"
    assert_exact(later, state(ob, newest[0]))  # a restore can itself be restored
    with pytest.raises(AssertionError):
        assert_exact(original, state(ob, action))


def test_restore_without_backups_is_refused(empty_scene):
    assert not restore_op.SYNERGIST_OT_restore_backup.poll(bpy.context)
    with pytest.raises(SynergistError, match="no backup Action"):
        restore_op.restore(bpy.context)


def test_backup_of_another_id_restores_into_its_own_slot(keyed):
    """A rig's Action (the Adapt stage stashes the sim Action): restored by ID type."""
    ob, action, fc = keyed
    rig = bpy.data.objects.new("Rig", None)
    bpy.context.scene.collection.objects.link(rig)
    sim = fcurves.new_action("Rig Synergist sim")
    fcurves.assign(rig, sim)
    loc = fcurves.ensure(sim, "location", 2, id_data=rig)
    fcurves.write_keys(loc, [1, 50, 99], [0.0, 2.0, -1.0], handles="ALIGNED")
    before = {k: fcurves.read_curve(f) for k, f in ((0, loc),)}
    b = backups.stash(sim, "Adapt", "OBJECT")
    fcurves.write_keys(loc, [1, 2], [5.0, 5.0])
    backups.restore(b, rig)
    after = fcurves.read_curve(fcurves.find(sim, "location", 2, id_data=rig))
    assert after.handle_left_type == ("ALIGNED",) * 3
    np.testing.assert_array_equal(after.co, before[0].co)
    np.testing.assert_array_equal(after.handle_right, before[0].handle_right)


# ------------------------------------------------------------------ re-extraction keeps edits


def _key(fc, k=2):
    return fc.keyframe_points[k]


def _edit_value(obj, a):
    _key(_syn(obj, a)).co.y += 0.05


def _edit_frame(obj, a):
    _key(_syn(obj, a)).co.x += 0.5


def _edit_left_handle(obj, a):
    _key(_syn(obj, a)).handle_left.y += 0.05


def _edit_right_handle(obj, a):
    _key(_syn(obj, a)).handle_right.x += 0.25


def _edit_left_type(obj, a):
    _key(_syn(obj, a)).handle_left_type = "ALIGNED"


def _edit_right_type(obj, a):
    _key(_syn(obj, a)).handle_right_type = "VECTOR"


def _edit_interpolation(obj, a):
    _key(_syn(obj, a)).interpolation = "LINEAR"


def _edit_easing(obj, a):
    _key(_syn(obj, a)).easing = "EASE_IN"


def _edit_back(obj, a):
    k = _key(_syn(obj, a))
    k.interpolation, k.back = "BACK", 2.5


def _edit_extrapolation(obj, a):
    _syn(obj, a).extrapolation = "LINEAR"


def _edit_modifier(obj, a):
    _syn(obj, a).modifiers.new("NOISE").strength = 0.1


def _edit_weight_modifier(obj, a):
    fcurves.find(a, '["weight_DeltA_1"]', id_data=obj).modifiers.new("LIMITS").use_max_y = True


def _edit_weight_value(obj, a):
    fcurves.find(a, '["weight_Bic_2"]', id_data=obj).keyframe_points[0].co.y += 0.01


def _edit_key_added(obj, a):
    fc = _syn(obj, a)
    frames = fcurves.read_keys(fc)[0]
    fc.keyframe_points.insert(float(frames[2] + frames[3]) / 2.0, 0.5)


def _edit_key_deleted(obj, a):
    fc = _syn(obj, a)
    fc.keyframe_points.remove(fc.keyframe_points[3])


def _edit_curve_deleted(obj, a):
    fcurves.remove(a, fcurves.find(a, '["synergy_2"]', id_data=obj), obj)


def _syn(obj, a):
    return fcurves.find(a, '["synergy_1"]', id_data=obj)


EDITS = [_edit_value, _edit_frame, _edit_left_handle, _edit_right_handle, _edit_left_type, _edit_right_type,
         _edit_interpolation, _edit_easing, _edit_back, _edit_extrapolation, _edit_modifier,
         _edit_weight_modifier, _edit_weight_value, _edit_key_added, _edit_key_deleted, _edit_curve_deleted]


def test_unedited_actions_are_reused_after_a_stash(extracted):
    obj, result = extracted
    actions = controls.trial_actions(obj)
    assert not any(controls.is_edited(obj, a) for a in actions)  # still clean after save and reload
    before = {a.name: state(obj, a) for a in actions}
    names = {a.name for a in bpy.data.actions}
    extract.apply(bpy.context, result)
    assert {a.name for a in bpy.data.actions if not backups.is_backup(a)} == names
    assert len(backups.backups()) == len(actions) and controls.get_result(obj)["kept_edited"] == []
    for a in actions:
        (b,) = backups.backups(a.name)
        assert backups.info(b)["operation"] == "Re-extract"
        assert_exact(before[a.name], state(obj, b))


@pytest.mark.parametrize("edit", EDITS, ids=[e.__name__[6:] for e in EDITS])
def test_reextraction_keeps_every_kind_of_edit(extracted, edit):
    obj, result = extracted
    actions = controls.trial_actions(obj)
    target = actions[4]
    edit(obj, target)
    assert controls.is_edited(obj, target), edit.__name__
    assert not controls.is_edited(obj, actions[5])
    mine = state(obj, target)
    name = target.name
    trial = target[controls.TRIAL_KEY]["trial"]
    names = {a.name for a in bpy.data.actions}
    extract.apply(bpy.context, result)
    target = bpy.data.actions[name]
    assert_exact(mine, state(obj, target))  # the edit survives, to the bit
    assert controls.get_result(obj)["kept_edited"] == [name]
    new = {a.name for a in bpy.data.actions if not backups.is_backup(a)} - names
    assert len(new) == 1 and bpy.data.actions[next(iter(new))][controls.TRIAL_KEY]["trial"] == trial
    assert backups.backups(name) == []  # the edited Action was never replaced, so never stashed


def test_second_reextraction_reuses_the_fresh_action(extracted):
    obj, result = extracted
    target = controls.trial_actions(obj)[4]
    name, trial = target.name, target[controls.TRIAL_KEY]["trial"]
    _edit_easing(obj, target)
    mine = state(obj, target)
    names = {a.name for a in bpy.data.actions}
    extract.apply(bpy.context, result)
    fresh = {a.name for a in bpy.data.actions if not backups.is_backup(a)} - names
    extract.apply(bpy.context, result)
    assert {a.name for a in bpy.data.actions if not backups.is_backup(a)} - names == fresh and len(fresh) == 1
    assert_exact(mine, state(obj, bpy.data.actions[name]))
    assert len([a for a in controls.trial_actions() if a[controls.TRIAL_KEY]["trial"] == trial]) == 2
    assert controls.get_result(obj)["kept_edited"] == [name]
    assert [backups.info(b)["operation"] for b in backups.backups(next(iter(fresh)))] == ["Re-extract"]


def test_reduce_keys_stashes_the_curves_it_replaces(extracted):
    obj, result = extracted
    action = fcurves.active_action(obj)
    _edit_value(obj, action)
    mine = state(obj, action)
    bpy.context.scene.synergist.key_tolerance = 0.002
    assert bpy.ops.synergist.reduce_keys() == {"FINISHED"}
    (b,) = backups.backups(action.name)
    assert backups.info(b)["operation"] == "Reduce Keys"
    assert_exact(mine, state(obj, b))


# ------------------------------------------------------------------ optimise three times, restore each


def _optimise_scene():
    """The demo arm with its sparse keyed target and perturbed planted controls (the scene of
    test_optimise_blender)."""
    from test_optimise_blender import build_scene

    scene, rig, obj, act, keyed = build_scene()
    return scene, obj, act


def test_optimise_three_times_and_restore_each_earlier_state_exactly():
    scene, obj, act = _optimise_scene()
    # a hand edit first: the state Optimise replaces is the user's
    fc = _syn(obj, act)
    _key(fc, 1).co.y += 0.02
    _key(fc, 1).handle_left_type = "ALIGNED"
    fc.extrapolation = "LINEAR"
    states = [state(obj, act)]
    for run in range(3):
        b, res = optimise.optimise_scene(scene, max_iter=2)
        assert backups.info(b)["operation"] == "Optimise" and b.use_fake_user
        assert_exact(states[-1], state(obj, b))
        states.append(state(obj, act))
    for k in range(3):  # each optimisation changed the curves
        with pytest.raises(AssertionError):
            assert_exact(states[k], states[k + 1])
    made = backups.backups(act.name)
    assert len(made) == 3  # newest first: the states before runs 3, 2, 1
    compared = 0
    for k, b in enumerate(reversed(made)):  # restore S0, S1, S2 in turn
        assert bpy.ops.synergist.restore_backup(backup=b.name) == {"FINISHED"}
        compared += assert_exact(states[k], state(obj, act))
    # the first Restore stashed S3: restore it too
    first_restore = [b for b in backups.backups(act.name) if backups.info(b)["operation"] == "Restore"][-1]
    assert bpy.ops.synergist.restore_backup(backup=first_restore.name) == {"FINISHED"}
    compared += assert_exact(states[3], state(obj, act))
    assert len(backups.backups(act.name)) == 3 + 4 and compared > 0
    print(f"restored 4 states exactly, {compared} keys compared")


def test_adapt_stashes_the_sim_action_it_replaces():
    from synergist.addon.scene import adapt, simulate
    from synergist.sim.thesis import description as sim_desc

    scene, obj, act = _optimise_scene()
    sim_action, _ = simulate.simulate_scene(scene)
    name = sim_action.name
    rig = scene.synergist.armature
    before = {(fc.data_path, fc.array_index): fcurves.read_curve(fc) for fc in fcurves.all_fcurves(sim_action, rig)}
    zero = {d: 0.0 for d in sim_desc.DOFS}
    res = SimpleNamespace(desc=simulate.gather(scene).desc, r2_before=zero, r2_after=zero)
    adapt.apply(scene, SimpleNamespace(sim=None, kind="thesis"), res)
    (b,) = backups.backups(name)
    assert backups.info(b)["operation"] == "Adapt" and bpy.data.actions[name] != b
    kept = {(fc.data_path, fc.array_index): fcurves.read_curve(fc) for fc in fcurves.all_fcurves(b, rig)}
    assert kept.keys() == before.keys() and len(kept) > 0
    for k in kept:
        np.testing.assert_array_equal(kept[k].co, before[k].co)


def test_restore_remakes_a_deleted_action(keyed):
    ob, action, fc = keyed
    want = state(ob, action)
    b = backups.stash(action, "Optimise", ob.id_type)
    name = action.name
    bpy.data.actions.remove(action)
    target, saved = backups.restore(b, ob)
    assert target.name == name and saved is None and not backups.is_backup(target) and target.use_fake_user
    assert_exact(want, state(ob, target))
