"""The F-curve bridge (addon/bridge/fcurves.py) writes every handle type, interpolation, easing
and extrapolation Blender knows and reads each back unchanged; its enum codes are RNA's;
channelbags come from bpy_extras.anim_utils where the running Blender has it. Runs under bpy
4.2 (legacy Action.fcurves), 4.5 (slotted, no ensure helper) and 5.0 (slotted only)."""

import bpy
import numpy as np
import pytest
from bpy_extras import anim_utils

from synergist.addon.bridge import fcurves
from synergist.errors import SynergistError


def _rna(struct, prop):
    return [(e.identifier, e.value) for e in struct.bl_rna.properties[prop].enum_items]


KEY = bpy.types.Keyframe
HANDLES = [i for i, _ in _rna(KEY, "handle_left_type")]
INTERPS = [i for i, _ in _rna(KEY, "interpolation")]
EASINGS = [i for i, _ in _rna(KEY, "easing")]
EXTRAPS = [i for i, _ in _rna(bpy.types.FCurve, "extrapolation")]


@pytest.fixture
def ob(ctl):
    return ctl  # conftest.py: an Empty with synergy_1, synergy_2


@pytest.fixture
def fc(ob):
    action = fcurves.new_action("roundtrip")
    fcurves.assign(ob, action)
    return fcurves.ensure(action, '["synergy_1"]', group="Synergies", id_data=ob)


def test_enum_tables_are_rna_values():
    assert list(fcurves.HANDLE_TYPES.items()) == _rna(KEY, "handle_left_type")
    assert list(fcurves.HANDLE_TYPES.items()) == _rna(KEY, "handle_right_type")
    assert list(fcurves.INTERPOLATIONS.items()) == _rna(KEY, "interpolation")
    assert list(fcurves.EASINGS.items()) == _rna(KEY, "easing")
    assert list(fcurves.EXTRAPOLATIONS) == EXTRAPS
    # The values are not list positions (the ALIGNED/AUTO bug came from assuming they were).
    assert fcurves.HANDLE_TYPES["ALIGNED"] != HANDLES.index("ALIGNED")
    assert len(HANDLES) == 5 and len(INTERPS) == 13 and len(EASINGS) == 4 and len(EXTRAPS) == 2


@pytest.mark.parametrize("handle", HANDLES)
def test_write_bezier_keys_every_handle_type(fc, handle):
    """The bug of issue 10: write ALIGNED, read back AUTO (and the reverse)."""
    frames, values = [1.0, 10.0, 20.0], [0.0, 1.0, 0.5]
    left = [[0.0, 0.0], [7.0, 0.8], [17.0, 0.6]]
    right = [[3.0, 0.1], [13.0, 1.2], [23.0, 0.4]]
    fcurves.write_bezier_keys(fc, frames, values, left, right, handle_type=handle)
    assert [k.handle_left_type for k in fc.keyframe_points] == [handle] * 3
    assert [k.handle_right_type for k in fc.keyframe_points] == [handle] * 3
    c = fcurves.read_curve(fc)
    assert c.handle_left_type == c.handle_right_type == (handle,) * 3


@pytest.mark.parametrize("handle", HANDLES)
def test_write_keys_every_handle_type(fc, handle):
    fcurves.write_keys(fc, [1, 5, 9], [0.0, 1.0, 0.0], handles=handle)
    assert [k.handle_left_type for k in fc.keyframe_points] == [handle] * 3
    assert [k.handle_right_type for k in fc.keyframe_points] == [handle] * 3
    assert [k.interpolation for k in fc.keyframe_points] == ["BEZIER"] * 3


def _curve_with_every_value(data_path="['x']"):
    """A Curve whose keys run through every handle type (left and right in different
    orders), every interpolation and every easing, with distinct handles and parameters."""
    n = len(INTERPS)  # 13 keys
    frames = 1.0 + 4.0 * np.arange(n)
    values = np.linspace(0.1, 0.9, n)
    co = np.stack([frames, values], axis=1).astype(np.float32)
    hl = (co - [1.25, 0.0625]).astype(np.float32)
    hr = (co + [1.5, 0.03125]).astype(np.float32)
    return fcurves.Curve(
        data_path, 0, "Synergies", co=co, handle_left=hl, handle_right=hr,
        back=np.linspace(0.5, 3.0, n).astype(np.float32), amplitude=np.linspace(0.1, 0.7, n).astype(np.float32),
        period=np.linspace(0.2, 2.0, n).astype(np.float32),
        interpolation=tuple(INTERPS), easing=tuple(EASINGS[k % len(EASINGS)] for k in range(n)),
        handle_left_type=tuple(HANDLES[k % 5] for k in range(n)),
        handle_right_type=tuple(HANDLES[(3 * k + 1) % 5] for k in range(n)),
        type=tuple("KEYFRAME" if k % 2 else "BREAKDOWN" for k in range(n)), extrapolation="LINEAR")


def _assert_curve_equal(a, b):
    for attr in ("co", "handle_left", "handle_right", "back", "amplitude", "period"):
        np.testing.assert_array_equal(getattr(a, attr), getattr(b, attr), err_msg=attr)
    for attr in ("interpolation", "easing", "handle_left_type", "handle_right_type", "type", "extrapolation",
                 "auto_smoothing", "mute", "modifiers"):
        assert getattr(a, attr) == getattr(b, attr), attr


def test_every_interpolation_easing_and_handle_type_round_trips(fc):
    want = _curve_with_every_value(fc.data_path)
    assert set(want.handle_left_type) == set(HANDLES) == set(want.handle_right_type)
    assert set(want.interpolation) == set(INTERPS) and set(want.easing) == set(EASINGS)
    fcurves.write_curve(fc, want)
    got = fcurves.read_curve(fc)
    _assert_curve_equal(want, got)
    # Read independently of the bridge, through each key's RNA strings.
    kp = fc.keyframe_points
    assert tuple(k.interpolation for k in kp) == want.interpolation
    assert tuple(k.easing for k in kp) == want.easing
    assert tuple(k.handle_left_type for k in kp) == want.handle_left_type
    assert tuple(k.handle_right_type for k in kp) == want.handle_right_type
    assert tuple(kp[3].handle_left) == tuple(float(x) for x in want.handle_left[3])


@pytest.mark.parametrize("extrapolation", EXTRAPS)
def test_every_extrapolation_round_trips(fc, extrapolation):
    want = _curve_with_every_value(fc.data_path)
    want.extrapolation = extrapolation
    fcurves.write_curve(fc, want)
    assert fc.extrapolation == extrapolation
    assert fcurves.read_curve(fc).extrapolation == extrapolation
    # and it takes effect: LINEAR continues the end slope, CONSTANT holds the end value
    end = float(want.co[-1, 0])
    after = fc.evaluate(end + 10.0)
    assert (after == pytest.approx(float(want.co[-1, 1]), abs=1e-6)) == (extrapolation == "CONSTANT")


def test_copy_keys_is_exact_with_modifiers(ob, fc):
    fcurves.write_curve(fc, _curve_with_every_value(fc.data_path))
    cyc = fc.modifiers.new("CYCLES")
    cyc.mode_before, cyc.cycles_after = "MIRROR", 3
    noise = fc.modifiers.new("NOISE")
    noise.strength, noise.phase = 0.25, 2.5
    env = fc.modifiers.new("ENVELOPE")
    env.control_points.add(10.0)  # min / max by foreach_set: by attribute they crash Blender (test_envelope_stress.py)
    env.control_points.foreach_set("min", [-0.25])
    env.control_points.foreach_set("max", [0.5])
    gen = fc.modifiers.new("GENERATOR")
    gen.poly_order, gen.use_restricted_range, gen.frame_start, gen.frame_end = 2, True, 5.0, 30.0
    gen.coefficients[2] = 0.125
    dst = fcurves.ensure(fcurves.active_action(ob), '["synergy_2"]', id_data=ob)
    fcurves.copy_keys(fc, dst)
    a, b = fcurves.read_curve(fc), fcurves.read_curve(dst)
    _assert_curve_equal(a, b)
    assert [m["type"] for m in b.modifiers] == ["CYCLES", "NOISE", "ENVELOPE", "GENERATOR"]
    assert b.modifiers[3]["frame_start"] == 5.0 and b.modifiers[3]["coefficients"][2] == 0.125
    assert b.modifiers[2]["control_points"] == [(10.0, -0.25, 0.5)]
    assert b.modifiers[0]["mode_before"] == "MIRROR" and b.modifiers[1]["strength"] == 0.25
    np.testing.assert_allclose(fcurves.evaluate(dst, [3.3, 40.0, 77.7]), fcurves.evaluate(fc, [3.3, 40.0, 77.7]))


def test_unknown_enum_value_is_a_one_line_error(fc):
    with pytest.raises(SynergistError, match=r"synergy_1.*'SMOOTH' is not one of FREE"):
        fcurves.write_keys(fc, [1, 2], [0.0, 1.0], handles="SMOOTH")
    with pytest.raises(SynergistError, match="interpolation: 3 values for 2 keys"):
        fcurves.write_keys(fc, [1, 2], [0.0, 1.0], interpolation=("LINEAR",) * 3)


def test_channelbag_from_anim_utils_where_blender_has_it(ob):
    action = fcurves.new_action("bags")
    fcurves.assign(ob, action)
    fc = fcurves.ensure(action, '["synergy_1"]', id_data=ob)
    ensure_helper = getattr(anim_utils, "action_ensure_channelbag_for_slot", None)
    if not fcurves.SLOTTED:  # Blender 4.2/4.3: the legacy list on the Action
        assert bpy.app.version < (4, 4, 0) and ensure_helper is None
        assert fcurves.fcurve_collection(action, ob) == action.fcurves and fc in list(action.fcurves)
        return
    slot = ob.animation_data.action_slot
    assert slot is not None and slot.target_id_type == "OBJECT"
    if ensure_helper is not None:  # Blender 5.0: the bridge's ensure is anim_utils'
        assert fcurves._ENSURE_BAG is ensure_helper
        assert ensure_helper(action, slot).fcurves.find('["synergy_1"]') == fc
    else:  # Blender 4.4/4.5: the same layer / strip / channelbag walk
        assert bpy.app.version < (5, 0, 0)
        assert action.layers[0].strips[0].channelbag(slot).fcurves.find('["synergy_1"]') == fc
    getter = getattr(anim_utils, "action_get_channelbag_for_slot", None)
    if getter is not None:
        assert getter(action, slot).fcurves.find('["synergy_1"]') == fc
    assert len(action.layers) == 1 and len(action.layers[0].strips) == 1  # no duplicate bags
    fcurves.ensure(action, '["synergy_2"]', id_data=ob)
    assert len(action.layers) == 1 and len(fcurves.all_fcurves(action, ob)) == 2
