"""The Action bridge (addon/bridge/fcurves.py) in real Blender: create, find, bulk write, read, evaluate,
per-ID slots, and survival through save and reload. Also run under bpy 4.2 and 4.5 by
`make test-compat` (Blender's pre-slotted and slotted-with-legacy APIs)."""

import bpy
import numpy as np
import pytest

from synergist.addon.bridge import fcurves as fcb  # the package's module (it imports synergist.errors)
from synergist.errors import SynergistError


# the `ctl` fixture (an Empty with synergy_1, synergy_2) is conftest.py's


def test_write_read_evaluate(ctl):
    action = fcb.new_action("throw_2m_01")
    fcb.assign(ctl, action)
    fc = fcb.ensure(action, '["synergy_1"]', group="Synergies", id_data=ctl)
    frames = np.arange(1, 201, dtype=float)
    values = 0.5 + 0.4 * np.sin(frames / 20.0)
    fcb.write_keys(fc, frames, values, interpolation="LINEAR")
    f, v = fcb.read_keys(fc)
    np.testing.assert_allclose(f, frames)
    np.testing.assert_allclose(v, values, atol=1e-6)
    np.testing.assert_allclose(fcb.evaluate(fc, [10.5]), [(values[9] + values[10]) / 2], atol=1e-6)
    bpy.context.scene.frame_set(50)
    assert ctl["synergy_1"] == pytest.approx(values[49], abs=1e-6)
    assert fcb.find(action, '["synergy_1"]', id_data=ctl) == fc
    assert fcb.find(action, '["synergy_2"]', id_data=ctl) is None
    assert fcb.ensure(action, '["synergy_1"]', id_data=ctl) == fc  # no duplicate
    assert len(fcb.all_fcurves(action, ctl)) == 1
    fcb.write_keys(fc, [1, 2], [0.1, 0.2])  # rewriting replaces all keys
    assert len(fc.keyframe_points) == 2
    with pytest.raises(ValueError, match="synergy_1"):
        fcb.write_keys(fc, [1, 2, 3], [0.1, 0.2])


def test_actions_switch_per_trial(ctl):
    a1, a2 = fcb.new_action("t1"), fcb.new_action("t2")
    for action, value in ((a1, 0.25), (a2, 0.75)):
        fcb.assign(ctl, action)
        fc = fcb.ensure(action, '["synergy_1"]', id_data=ctl)
        fcb.write_keys(fc, [1, 100], [value, value])
    for action, value in ((a1, 0.25), (a2, 0.75), (a1, 0.25)):
        fcb.assign(ctl, action)
        assert fcb.active_action(ctl) == action
        bpy.context.scene.frame_set(10)
        assert ctl["synergy_1"] == pytest.approx(value)


def test_survives_save_and_reload(ctl, tmp_path):
    action = fcb.new_action("keep")
    action.use_fake_user = True
    fcb.assign(ctl, action)
    fc = fcb.ensure(action, '["synergy_2"]', index=0, group="Synergies", id_data=ctl)
    fcb.write_keys(fc, [1, 5, 9], [0.0, 1.0, 0.0])
    path = str(tmp_path / "f.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=path)
    ob = bpy.data.objects["ctl"]
    action = fcb.active_action(ob)
    assert action.name == "keep"
    fc = fcb.find(action, '["synergy_2"]', id_data=ob)
    assert fc is not None and fc.group is not None and fc.group.name == "Synergies"
    np.testing.assert_allclose(fcb.read_keys(fc)[1], [0.0, 1.0, 0.0])


def test_key_settings_one_for_all_or_one_per_key_and_bad_names_named(ctl):
    """interpolation / handles / easing: one identifier for every key (one code, no per-key
    lookups) or one per key; an unknown identifier is a one-line error naming the F-curve and
    the value, and the keys written before stay."""
    action = fcb.new_action("settings")
    fcb.assign(ctl, action)
    fc = fcb.ensure(action, '["synergy_1"]', id_data=ctl)
    fcb.write_keys(fc, [1, 5, 9], [0.0, 1.0, 0.0], interpolation="LINEAR", handles="VECTOR")
    kp = fc.keyframe_points
    assert [k.interpolation for k in kp] == ["LINEAR"] * 3
    assert [k.handle_left_type for k in kp] == ["VECTOR"] * 3 and [k.handle_right_type for k in kp] == ["VECTOR"] * 3
    fcb.write_keys(fc, [1, 5, 9], [0.0, 1.0, 0.0], interpolation=("CONSTANT", "LINEAR", "BEZIER"))
    assert [k.interpolation for k in fc.keyframe_points] == ["CONSTANT", "LINEAR", "BEZIER"]
    for bad in ("LINEARR", ("LINEAR", "NOPE", "LINEAR")):
        with pytest.raises(SynergistError, match=r'synergy_1.*interpolation.*(LINEARR|NOPE).*not one of') as e:
            fcb.write_keys(fc, [1, 5, 9], [0.0, 1.0, 0.0], interpolation=bad)
        assert "\n" not in str(e.value)
    with pytest.raises(SynergistError, match="2 values for 3 keys"):
        fcb.write_keys(fc, [1, 5, 9], [0.0, 1.0, 0.0], easing=("AUTO", "EASE_IN"))
    assert [k.interpolation for k in fc.keyframe_points] == ["CONSTANT", "LINEAR", "BEZIER"]  # untouched


def _digest_attribute_by_attribute(curves):
    """The fingerprint as saved files' hashes (controls.HASH_KEY) were made: each key attribute
    read and hashed on its own."""
    import hashlib

    h = hashlib.sha1()
    for fc in sorted(curves, key=lambda f: (f.data_path, f.array_index)):
        kp = fc.keyframe_points
        n = len(kp)
        h.update(f"{fc.data_path}[{fc.array_index}]:{n}:{fc.extrapolation}:{fc.auto_smoothing}:{fc.mute}".encode())
        for attr, width in fcb._KEY_FLOATS:
            buf = np.empty(width * n, dtype=np.float32)
            kp.foreach_get(attr, buf)
            h.update(np.round(buf.astype(np.float64), 6).tobytes())
        for attr, _ in fcb._KEY_ENUMS:
            buf = np.empty(n, dtype=np.int32)
            kp.foreach_get(attr, buf)
            h.update(buf.tobytes())
    return h.hexdigest()


def test_keys_fingerprint_is_the_saved_files_digest_and_sees_every_key_setting(ctl):
    action = fcb.new_action("fp")
    fcb.assign(ctl, action)
    curves = []
    for i, name in enumerate(("synergy_1", "synergy_2")):
        fc = fcb.ensure(action, f'["{name}"]', id_data=ctl)
        fcb.write_keys(fc, [1, 5, 9, 14], [0.1 * i, 1.0, 0.3, 0.7], interpolation=("BEZIER", "LINEAR", "ELASTIC", "BACK"))
        curves.append(fc)
    first = fcb.keys_fingerprint(curves)
    assert first == _digest_attribute_by_attribute(curves)
    seen = {first}
    key = curves[1].keyframe_points[2]
    for edit in (lambda: setattr(key, "co", (9.0, 0.35)), lambda: setattr(key, "handle_right", (10.0, 0.9)),
                 lambda: setattr(key, "period", 2.5), lambda: setattr(key, "easing", "EASE_IN"),
                 lambda: setattr(key, "handle_left_type", "VECTOR"), lambda: setattr(key, "type", "BREAKDOWN"),
                 lambda: setattr(curves[0], "extrapolation", "LINEAR")):
        edit()
        fp = fcb.keys_fingerprint(curves)
        assert fp not in seen and fp == _digest_attribute_by_attribute(curves)
        seen.add(fp)
    assert fcb.keys_fingerprint([]) == _digest_attribute_by_attribute([])


def test_set_key_values_equals_writing_the_keys_anew(ctl):
    """The live fast path rewrites the key coordinates only: the handles Blender recalculates
    (automatic and vector types) and the evaluated curve equal a full write_keys, bit for bit."""
    action = fcb.new_action("fast")
    fcb.assign(ctl, action)
    frames = np.arange(1, 121, dtype=float)
    a, b = np.sin(frames / 9.0), np.cos(frames / 7.0) * 0.8

    def keys(fc):
        out = {}
        for attr in ("co", "handle_left", "handle_right"):
            buf = np.empty(2 * len(fc.keyframe_points), dtype=np.float32)
            fc.keyframe_points.foreach_get(attr, buf)
            out[attr] = buf
        return out

    for handles in ("AUTO_CLAMPED", "VECTOR"):
        for interp in ("LINEAR", "BEZIER"):
            fast = fcb.ensure(action, '["synergy_1"]', id_data=ctl)
            fcb.write_keys(fast, frames, a, interpolation=interp, handles=handles)
            fcb.set_key_values(fast, frames, b, interpolation=interp)
            got = keys(fast)
            fcb.write_keys(fast, frames, b, interpolation=interp, handles=handles)
            want = keys(fast)
            assert all(np.array_equal(got[k], want[k]) for k in want), (handles, interp)
            assert np.abs(want["handle_left"] - want["co"]).max() > 1e-3  # the handles are not on the keys
    fcb.set_key_values(fast, frames[:5], b[:5])  # another key count: written anew
    assert len(fast.keyframe_points) == 5
