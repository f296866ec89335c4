"""The one place that knows Blender's Action API, 4.2 through 5.0.

Blender 4.4 introduced slotted (layered) Actions: F-curves live in a channelbag per slot
inside a keyframe strip of a layer, and an ID picks its slot with
``animation_data.action_slot``. Blender 5.0 removed the legacy ``Action.fcurves``.
Blender 4.2/4.3 only have ``Action.fcurves``. Everything else in Synergist creates,
finds, reads and writes F-curves through the functions here.

Frames are Blender scene frames (float); values are in the property's own unit.
"""

import numpy as np

import bpy

SLOTTED = hasattr(bpy.types, "ActionSlot")  # Blender >= 4.4

_INTERP = {"CONSTANT": 0, "LINEAR": 1, "BEZIER": 2}


def new_action(name, id_type="OBJECT"):
    """A new Action (never reuses an existing one; Blender appends .001 on clashes)."""
    action = bpy.data.actions.new(name)
    if SLOTTED:
        action.slots.new(id_type=id_type, name=name[:60] or "Slot")
    return action


def _slot_for(action, id_data):
    if not SLOTTED:
        return None
    for slot in action.slots:
        if slot.target_id_type in (id_data.id_type, "UNSPECIFIED"):
            return slot
    return action.slots.new(id_type=id_data.id_type, name=id_data.name[:60])


def assign(id_data, action):
    """Make ``action`` the active Action of ``id_data`` (with a suitable slot on 4.4+)."""
    ad = id_data.animation_data or id_data.animation_data_create()
    ad.action = action
    if SLOTTED and action is not None:
        slot = _slot_for(action, id_data)
        if ad.action_slot != slot:
            ad.action_slot = slot
    return action


def active_action(id_data):
    ad = id_data.animation_data
    return ad.action if ad else None


def _channelbag(action, slot, ensure):
    if ensure:
        if not action.layers:
            action.layers.new("Layer")
        layer = action.layers[0]
        if not layer.strips:
            layer.strips.new(type="KEYFRAME")
        return layer.strips[0].channelbag(slot, ensure=True)
    for layer in action.layers:
        for strip in layer.strips:
            bag = strip.channelbag(slot)
            if bag is not None:
                return bag
    return None


def fcurve_collection(action, id_data=None, ensure=False):
    """The F-curve collection of ``action`` for ``id_data`` (its slot), or None."""
    if not SLOTTED:
        return action.fcurves
    if id_data is not None:
        slot = _slot_for(action, id_data) if ensure else next(
            (s for s in action.slots if s.target_id_type in (id_data.id_type, "UNSPECIFIED")), None)
    else:
        slot = action.slots[0] if action.slots else (
            action.slots.new(id_type="OBJECT", name=action.name[:60]) if ensure else None)
    if slot is None:
        return None
    bag = _channelbag(action, slot, ensure)
    return bag.fcurves if bag is not None else None


def all_fcurves(action, id_data=None):
    coll = fcurve_collection(action, id_data)
    return list(coll) if coll is not None else []


def find(action, data_path, index=0, id_data=None):
    coll = fcurve_collection(action, id_data)
    return coll.find(data_path, index=index) if coll is not None else None


def ensure(action, data_path, index=0, group=None, id_data=None):
    """Find or create the F-curve ``data_path[index]`` in ``action``."""
    coll = fcurve_collection(action, id_data, ensure=True)
    fc = coll.find(data_path, index=index)
    if fc is None:
        if group:
            try:
                fc = coll.new(data_path, index=index, group_name=group) if SLOTTED else coll.new(
                    data_path, index=index, action_group=group)
            except TypeError:  # Blender 4.4/4.5: channelbag F-curves take no group name
                fc = coll.new(data_path, index=index)
                _set_group(action, fc, group)
        else:
            fc = coll.new(data_path, index=index)
    return fc


def _set_group(action, fcurve, group):
    """Put ``fcurve`` into the channel group ``group`` of its channelbag (Blender 4.4/4.5)."""
    for layer in action.layers:
        for strip in layer.strips:
            for bag in strip.channelbags:
                if bag.fcurves.find(fcurve.data_path, index=fcurve.array_index) == fcurve:
                    fcurve.group = bag.groups.get(group) or bag.groups.new(group)
                    return


def remove(action, fcurve, id_data=None):
    fcurve_collection(action, id_data).remove(fcurve)


def write_keys(fcurve, frames, values, interpolation="BEZIER", handles="AUTO_CLAMPED"):
    """Replace all keys of ``fcurve`` with (frames, values), bulk-written with foreach_set."""
    frames = np.asarray(frames, dtype=np.float64).ravel()
    values = np.asarray(values, dtype=np.float64).ravel()
    if frames.shape != values.shape:
        raise ValueError(f"F-curve {fcurve.data_path}: {frames.size} frames but {values.size} values")
    kp = fcurve.keyframe_points
    kp.clear()
    n = frames.size
    if n == 0:
        return fcurve
    kp.add(n)
    co = np.empty(2 * n, dtype=np.float32)
    co[0::2] = frames
    co[1::2] = values
    kp.foreach_set("co", co)
    kp.foreach_set("interpolation", np.full(n, _INTERP[interpolation], dtype=np.int32))
    for key in kp:
        key.handle_left_type = handles
        key.handle_right_type = handles
    fcurve.update()
    return fcurve


def read_keys(fcurve):
    """(frames, values) of the keys of ``fcurve`` as float64 arrays."""
    kp = fcurve.keyframe_points
    co = np.empty(2 * len(kp), dtype=np.float32)
    kp.foreach_get("co", co)
    return co[0::2].astype(np.float64), co[1::2].astype(np.float64)


def evaluate(fcurve, frames):
    """Values of ``fcurve`` at ``frames`` (float scene frames)."""
    return np.array([fcurve.evaluate(float(f)) for f in np.ravel(frames)], dtype=np.float64)


def set_key_values(fcurve, frames, values, interpolation="LINEAR"):
    """Like :func:`write_keys`, but when ``fcurve`` already has one key per frame only the
    key coordinates are rewritten (one foreach_set: the fast path of live updates)."""
    frames = np.asarray(frames, dtype=np.float64).ravel()
    values = np.asarray(values, dtype=np.float64).ravel()
    kp = fcurve.keyframe_points
    if len(kp) != frames.size or frames.size != values.size:
        return write_keys(fcurve, frames, values, interpolation=interpolation, handles="VECTOR")
    co = np.empty(2 * frames.size, dtype=np.float32)
    co[0::2] = frames
    co[1::2] = values
    kp.foreach_set("co", co)
    if interpolation != "BEZIER":  # handles are unused: keep them on the keys
        kp.foreach_set("handle_left", co)
        kp.foreach_set("handle_right", co)
    fcurve.update()
    return fcurve


_HANDLE_TYPES = {"FREE": 0, "ALIGNED": 1, "VECTOR": 2, "AUTO": 3, "AUTO_CLAMPED": 4}


def write_bezier_keys(fcurve, frames, values, left, right, handle_type="FREE"):
    """Replace the keys of ``fcurve`` with Bezier keys whose handles are given.

    ``left``/``right``: (K x 2) handle positions (frame, value), e.g. from
    ``sim.keys.bezier_handles`` so that the F-curve reproduces a PCHIP curve exactly.
    """
    frames = np.asarray(frames, dtype=np.float64).ravel()
    values = np.asarray(values, dtype=np.float64).ravel()
    left = np.asarray(left, dtype=np.float64).reshape(-1, 2)
    right = np.asarray(right, dtype=np.float64).reshape(-1, 2)
    n = frames.size
    if values.size != n or left.shape[0] != n or right.shape[0] != n:
        raise ValueError(f"F-curve {fcurve.data_path}: {n} frames, {values.size} values, "
                         f"{left.shape[0]}/{right.shape[0]} handles")
    kp = fcurve.keyframe_points
    kp.clear()
    if n == 0:
        return fcurve
    kp.add(n)
    kp.foreach_set("co", np.stack([frames, values], axis=1).astype(np.float32).ravel())
    kp.foreach_set("interpolation", np.full(n, _INTERP["BEZIER"], dtype=np.int32))
    code = np.full(n, _HANDLE_TYPES[handle_type], dtype=np.int32)
    kp.foreach_set("handle_left_type", code)
    kp.foreach_set("handle_right_type", code)
    kp.foreach_set("handle_left", left.astype(np.float32).ravel())
    kp.foreach_set("handle_right", right.astype(np.float32).ravel())
    fcurve.update()
    return fcurve


def keys_fingerprint(fcurve_list):
    """A string that changes when any key (frame, value, handles) of the F-curves changes."""
    import hashlib

    h = hashlib.sha1()
    for fc in fcurve_list:
        kp = fc.keyframe_points
        buf = np.empty(6 * len(kp), dtype=np.float32)
        if len(kp):
            co, hl, hr = (np.empty(2 * len(kp), dtype=np.float32) for _ in range(3))
            kp.foreach_get("co", co)
            kp.foreach_get("handle_left", hl)
            kp.foreach_get("handle_right", hr)
            buf = np.concatenate([co, hl, hr])
        h.update(fc.data_path.encode())
        h.update(np.round(buf.astype(np.float64), 6).tobytes())
    return h.hexdigest()


def copy_keys(src, dst):
    """Replace the keys of F-curve ``dst`` with exact copies of ``src``'s (coordinates,
    handles, handle types, interpolation, easing), bulk-copied with foreach_get/set."""
    ks, kd = src.keyframe_points, dst.keyframe_points
    n = len(ks)
    kd.clear()
    if n:
        kd.add(n)
        for attr, width, dtype in (("co", 2, np.float32), ("handle_left", 2, np.float32),
                                   ("handle_right", 2, np.float32), ("interpolation", 1, np.int32),
                                   ("handle_left_type", 1, np.int32), ("handle_right_type", 1, np.int32),
                                   ("easing", 1, np.int32)):
            buf = np.empty(width * n, dtype=dtype)
            ks.foreach_get(attr, buf)
            kd.foreach_set(attr, buf)
    dst.extrapolation = src.extrapolation
    dst.update()
    return dst
