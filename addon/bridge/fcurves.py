"""The one place that knows Blender's Action API, 4.2 through 5.0.

Blender 4.4 introduced slotted (layered) Actions: F-curves live in a channelbag per slot
inside a keyframe strip of a layer, and an ID picks its slot with
``animation_data.action_slot``. Blender 5.0 removed the legacy ``Action.fcurves``.
Blender 4.2/4.3 only have ``Action.fcurves``. Everything else in Synergist creates,
finds, reads and writes F-curves through the functions here.

Channelbags are found and made with ``bpy_extras.anim_utils.action_get_channelbag_for_slot`` /
``action_ensure_channelbag_for_slot`` where the running Blender has them (ensure: 5.0; get:
4.5+), with the same layer/strip walk as a fallback on 4.4/4.5, and ``Action.fcurves`` on 4.2.

Enum values (handle types, interpolation, easing, extrapolation) come from RNA
(``bpy.types.Keyframe.bl_rna.properties[...].enum_items``), never from a hand-written table:
``foreach_set``/``foreach_get`` take and give the RNA *value* of an enum item, which is not
its position in the list (``ALIGNED`` is 3 and ``AUTO`` 1 in every Blender 4.2-5.0).

Frames are Blender scene frames (float); values are in the property's own unit.
"""

import hashlib
from dataclasses import dataclass, field

import numpy as np

import bpy

from ...errors import SynergistError

try:
    from bpy_extras import anim_utils as _anim_utils
except ImportError:  # pragma: no cover - bpy always ships bpy_extras
    _anim_utils = None

SLOTTED = hasattr(bpy.types, "ActionSlot")  # Blender >= 4.4
_ENSURE_BAG = getattr(_anim_utils, "action_ensure_channelbag_for_slot", None)  # Blender >= 5.0
_GET_BAG = getattr(_anim_utils, "action_get_channelbag_for_slot", None)  # Blender >= 4.5


def _enum_values(rna_type, prop):
    """{identifier: RNA value} of the enum property ``prop`` of ``rna_type``, in RNA order."""
    return {e.identifier: int(e.value) for e in rna_type.bl_rna.properties[prop].enum_items}


# identifier -> the code foreach_set/foreach_get use (the RNA enum value)
HANDLE_TYPES = _enum_values(bpy.types.Keyframe, "handle_left_type")
INTERPOLATIONS = _enum_values(bpy.types.Keyframe, "interpolation")
EASINGS = _enum_values(bpy.types.Keyframe, "easing")
KEY_TYPES = _enum_values(bpy.types.Keyframe, "type")
EXTRAPOLATIONS = tuple(_enum_values(bpy.types.FCurve, "extrapolation"))


def _codes(table, names, n, what):
    """int32 codes of ``names`` (one identifier for all ``n`` keys, or one per key)."""
    try:
        if isinstance(names, str):  # one code for every key (a bake's usual case: no per-key lookups)
            return np.full(n, table[names], dtype=np.int32)
        names = tuple(names)
        if len(names) != n:
            raise SynergistError(f"{what}: {len(names)} values for {n} keys")
        return np.fromiter((table[x] for x in names), dtype=np.int32, count=n)
    except KeyError as exc:
        raise SynergistError(f"{what}: {exc.args[0]!r} is not one of {', '.join(table)}") from None


def _names(table, codes):
    back = {v: k for k, v in table.items()}
    return tuple(back.get(int(c), str(int(c))) for c in codes)


def new_action(name, id_type="OBJECT"):
    """A new Action (never reuses an existing one; Blender appends .001 on clashes)."""
    action = bpy.data.actions.new(name)
    if SLOTTED:
        action.slots.new(id_type=id_type, name=name[:60] or "Slot")
    return action


def _find_slot(action, id_type):
    if _anim_utils is not None and hasattr(_anim_utils, "action_get_first_suitable_slot"):
        return _anim_utils.action_get_first_suitable_slot(action, id_type)
    return next((s for s in action.slots if s.target_id_type in (id_type, "UNSPECIFIED")), None)


def _slot_for(action, id_data):
    if not SLOTTED:
        return None
    return _find_slot(action, id_data.id_type) or action.slots.new(id_type=id_data.id_type,
                                                                   name=id_data.name[:60])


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
        if _ENSURE_BAG is not None:
            return _ENSURE_BAG(action, slot)
        if not action.layers:  # Blender 4.4/4.5: the same steps as anim_utils' helper
            action.layers.new("Layer")
        layer = action.layers[0]
        if not layer.strips:
            layer.strips.new(type="KEYFRAME")
        return layer.strips[0].channelbag(slot, ensure=True)
    if _GET_BAG is not None:
        return _GET_BAG(action, slot)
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
        slot = _slot_for(action, id_data) if ensure else _find_slot(action, id_data.id_type)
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


def fresh_action(name, id_data, source=None, drop_paths=()):
    """A new Action ``name`` for ``id_data`` (fake user; an older Action of that name is removed):
    a copy of the Action ``source`` without its ``synergist*`` markers (the curves not in
    ``drop_paths`` keep their animation), or an empty Action; the F-curves whose data path is
    in ``drop_paths`` are removed. Not assigned to ``id_data``."""
    action = source.copy() if source is not None else new_action(name)
    for key in list(action.keys()):  # no Synergist markers inherited from the source
        if key.startswith("synergist"):
            del action[key]
    old = bpy.data.actions.get(name)
    if old is not None and old != action:
        bpy.data.actions.remove(old)
    action.name = name
    action.use_fake_user = True
    fcurve_collection(action, id_data, ensure=True)  # a slot for id_data (4.4+)
    drop = set(drop_paths)
    for fc in list(all_fcurves(action, id_data)):
        if fc.data_path in drop:
            remove(action, fc, id_data)
    return action


def _check_keys(fcurve, frames, values):
    frames = np.asarray(frames, dtype=np.float64).ravel()
    values = np.asarray(values, dtype=np.float64).ravel()
    if frames.shape != values.shape:
        raise SynergistError(f"F-curve {fcurve.data_path}: {frames.size} frames but {values.size} values")
    return frames, values


def _coords(frames, values):
    """Interleaved (frame, value) float32 pairs: the layout of ``foreach_set("co", ...)``."""
    co = np.empty(2 * frames.size, dtype=np.float32)
    co[0::2] = frames
    co[1::2] = values
    return co


def _replace_keys(fcurve, co):
    """Delete every key of ``fcurve`` and add one key per (frame, value) pair of ``co``;
    returns the keyframe points."""
    kp = fcurve.keyframe_points
    kp.clear()
    if co.size:
        kp.add(co.size // 2)
        kp.foreach_set("co", co)
    return kp


def write_keys(fcurve, frames, values, interpolation="BEZIER", handles="AUTO_CLAMPED", easing="AUTO"):
    """Replace all keys of ``fcurve`` with (frames, values), bulk-written with foreach_set.

    ``interpolation``, ``handles`` (both sides) and ``easing``: one RNA identifier for every
    key, or one per key. Handles start on the key (zero length); automatic and vector types
    are then computed by Blender.
    """
    frames, values = _check_keys(fcurve, frames, values)
    n = frames.size
    what = f"F-curve {fcurve.data_path}"
    interp = _codes(INTERPOLATIONS, interpolation, n, f"{what} interpolation")
    htype = _codes(HANDLE_TYPES, handles, n, f"{what} handle type")
    ease = _codes(EASINGS, easing, n, f"{what} easing")
    co = _coords(frames, values)
    kp = _replace_keys(fcurve, co)
    if n == 0:
        return fcurve
    kp.foreach_set("handle_left", co)
    kp.foreach_set("handle_right", co)
    kp.foreach_set("interpolation", interp)
    kp.foreach_set("easing", ease)
    kp.foreach_set("handle_left_type", htype)
    kp.foreach_set("handle_right_type", htype)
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
    key coordinates are rewritten (one foreach_set: the fast path of live updates). The handles
    are not written: ``update()`` puts automatic ones where :func:`write_keys` leaves them (bit
    for bit), other types stay (LINEAR and CONSTANT keys do not use them)."""
    frames = np.asarray(frames, dtype=np.float64).ravel()
    values = np.asarray(values, dtype=np.float64).ravel()
    kp = fcurve.keyframe_points
    if len(kp) != frames.size or frames.size != values.size:
        return write_keys(fcurve, frames, values, interpolation=interpolation, handles="VECTOR")
    kp.foreach_set("co", _coords(frames, values))
    fcurve.update()
    return fcurve


def write_bezier_keys(fcurve, frames, values, left, right, handle_type="FREE"):
    """Replace the keys of ``fcurve`` with Bezier keys whose handles are given.

    ``left``/``right``: (K x 2) handle positions (frame, value), e.g. from
    ``sim.keys.bezier_handles`` so that the F-curve reproduces a PCHIP curve exactly.
    ``handle_type``: one RNA identifier (both sides, every key) or one per key.
    """
    frames = np.asarray(frames, dtype=np.float64).ravel()
    values = np.asarray(values, dtype=np.float64).ravel()
    left = np.asarray(left, dtype=np.float64).reshape(-1, 2)
    right = np.asarray(right, dtype=np.float64).reshape(-1, 2)
    n = frames.size
    if values.size != n or left.shape[0] != n or right.shape[0] != n:
        raise SynergistError(f"F-curve {fcurve.data_path}: {n} frames, {values.size} values, "
                             f"{left.shape[0]}/{right.shape[0]} handles")
    code = _codes(HANDLE_TYPES, handle_type, n, f"F-curve {fcurve.data_path} handle type")
    kp = _replace_keys(fcurve, _coords(frames, values))
    if n == 0:
        return fcurve
    kp.foreach_set("interpolation", np.full(n, INTERPOLATIONS["BEZIER"], dtype=np.int32))
    kp.foreach_set("handle_left_type", code)
    kp.foreach_set("handle_right_type", code)
    kp.foreach_set("handle_left", left.astype(np.float32).ravel())
    kp.foreach_set("handle_right", right.astype(np.float32).ravel())
    fcurve.update()
    return fcurve


# ---------------------------------------------------------------- whole curves, exactly

_KEY_FLOATS = (("co", 2), ("handle_left", 2), ("handle_right", 2), ("back", 1), ("amplitude", 1),
               ("period", 1))
_KEY_FLOAT_WIDTH = sum(w for _, w in _KEY_FLOATS)  # floats per key
_KEY_ENUMS = (("interpolation", INTERPOLATIONS), ("easing", EASINGS), ("handle_left_type", HANDLE_TYPES),
              ("handle_right_type", HANDLE_TYPES), ("type", KEY_TYPES))
# Modifier properties that are UI state or read-only, not part of the curve's shape
_MOD_SKIP = {"rna_type", "type", "is_valid", "active", "show_expanded", "name"}


@dataclass
class Curve:
    """Everything of one F-curve that shapes it, as plain data (frames/values float32 as
    Blender stores them; enums as RNA identifiers, one per key)."""

    data_path: str
    array_index: int = 0
    group: str = ""
    co: np.ndarray = None  # (K x 2) frame, value
    handle_left: np.ndarray = None  # (K x 2)
    handle_right: np.ndarray = None  # (K x 2)
    back: np.ndarray = None  # (K,) BACK easing overshoot
    amplitude: np.ndarray = None  # (K,) ELASTIC amplitude
    period: np.ndarray = None  # (K,) ELASTIC period
    interpolation: tuple = ()
    easing: tuple = ()
    handle_left_type: tuple = ()
    handle_right_type: tuple = ()
    type: tuple = ()
    extrapolation: str = "CONSTANT"
    auto_smoothing: str = "NONE"
    mute: bool = False
    modifiers: list = field(default_factory=list)  # [{"type": ..., prop: value, ...}] in stack order

    def __len__(self):
        return 0 if self.co is None else int(self.co.shape[0])


def _rna_value(v):
    if hasattr(v, "__len__") and not isinstance(v, str):
        return tuple(float(x) if isinstance(x, float) else x for x in v)
    return v


def read_modifiers(fcurve):
    """The modifier stack of ``fcurve`` as plain dicts (every writable RNA property)."""
    out = []
    for mod in fcurve.modifiers:
        d = {"type": mod.type}
        for p in mod.bl_rna.properties:
            if p.identifier in _MOD_SKIP:
                continue
            if p.type == "COLLECTION":  # the Envelope's control points
                d[p.identifier] = [(float(c.frame), float(c.min), float(c.max))
                                   for c in getattr(mod, p.identifier)]
            elif not p.is_readonly:
                d[p.identifier] = _rna_value(getattr(mod, p.identifier))
        out.append(d)
    return out


def _write_control_points(points, values):
    """Envelope control points ``values`` [(frame, min, max)] into the empty ``points``.

    Only ``add(frame)`` and ``foreach_set``: writing ``min`` / ``max`` / ``frame`` of a point
    by attribute runs an RNA update that treats the 16-byte point as a whole modifier and reads
    past it (a native crash, seen on bpy 5.0.1 and 5.2.3)."""
    rows = sorted((float(f), float(lo), float(hi)) for f, lo, hi in values)
    for frame, _, _ in rows:
        points.add(frame)
    n = len(points)
    got = np.empty(n, dtype=np.float32)
    points.foreach_get("frame", got)
    by_frame = {np.float32(f): (lo, hi) for f, lo, hi in rows}  # add() keeps one point per frame
    lo = np.array([by_frame[f][0] for f in got], dtype=np.float32)
    hi = np.array([by_frame[f][1] for f in got], dtype=np.float32)
    points.foreach_set("min", lo)
    points.foreach_set("max", hi)


def write_modifiers(fcurve, modifiers):
    """Replace the modifier stack of ``fcurve`` with ``modifiers`` (from :func:`read_modifiers`)."""
    for mod in list(fcurve.modifiers):
        fcurve.modifiers.remove(mod)
    for d in modifiers:
        mod = fcurve.modifiers.new(d["type"])
        if mod is None:
            raise SynergistError(f"F-curve {fcurve.data_path}: cannot add a {d['type']} modifier here")
        for _ in range(2):  # twice: some values are clamped against others (frame_start/end)
            for k, v in d.items():
                if k == "type":
                    continue
                if k == "control_points":
                    if not len(mod.control_points):
                        _write_control_points(mod.control_points, v)
                    continue
                setattr(mod, k, v)
    return fcurve


def read_curve(fcurve):
    """A :class:`Curve` with every key attribute, the extrapolation and the modifiers."""
    kp = fcurve.keyframe_points
    n = len(kp)
    c = Curve(fcurve.data_path, int(fcurve.array_index), fcurve.group.name if fcurve.group else "")
    for attr, width in _KEY_FLOATS:
        buf = np.empty(width * n, dtype=np.float32)
        kp.foreach_get(attr, buf)
        setattr(c, attr, buf.reshape(n, width) if width > 1 else buf)
    for attr, table in _KEY_ENUMS:
        buf = np.empty(n, dtype=np.int32)
        kp.foreach_get(attr, buf)
        setattr(c, attr, _names(table, buf))
    c.extrapolation, c.auto_smoothing, c.mute = fcurve.extrapolation, fcurve.auto_smoothing, bool(fcurve.mute)
    c.modifiers = read_modifiers(fcurve)
    return c


def write_curve(fcurve, curve):
    """Make ``fcurve`` exactly ``curve`` (keys, handles, every enum, extrapolation, modifiers).

    Handles are written after their types and no handle is recalculated, so what is read back
    with :func:`read_curve` equals ``curve``.
    """
    kp = fcurve.keyframe_points
    kp.clear()
    # The curve's own settings first: setting them recalculates automatic handles.
    fcurve.extrapolation = curve.extrapolation
    fcurve.auto_smoothing = curve.auto_smoothing
    fcurve.mute = curve.mute
    write_modifiers(fcurve, curve.modifiers)
    n = len(curve)
    what = f"F-curve {fcurve.data_path}"
    if n:
        kp.add(n)
        for attr, table in _KEY_ENUMS:
            kp.foreach_set(attr, _codes(table, getattr(curve, attr), n, f"{what} {attr}"))
        for attr, width in _KEY_FLOATS:
            kp.foreach_set(attr, np.asarray(getattr(curve, attr), dtype=np.float32).reshape(n * width))
    return fcurve


def copy_keys(src, dst):
    """Make F-curve ``dst`` an exact copy of ``src``: coordinates, handles, handle types,
    interpolation, easing and its parameters, key types, extrapolation, modifiers."""
    return write_curve(dst, read_curve(src))


def _curve_bytes(fc, h):
    kp = fc.keyframe_points
    n = len(kp)
    h.update(f"{fc.data_path}[{fc.array_index}]:{n}:{fc.extrapolation}:{fc.auto_smoothing}:{fc.mute}".encode())
    # every float attribute into one buffer, rounded at once (hashed as one run of bytes: the
    # same digest as attribute by attribute, which saved files' hashes were made with)
    floats = np.empty(_KEY_FLOAT_WIDTH * n, dtype=np.float32)
    at = 0
    for attr, width in _KEY_FLOATS:
        kp.foreach_get(attr, floats[at:at + width * n])
        at += width * n
    h.update(np.round(floats.astype(np.float64), 6).tobytes())
    codes = np.empty((len(_KEY_ENUMS), n), dtype=np.int32)
    for i, (attr, _) in enumerate(_KEY_ENUMS):  # the RNA codes themselves: same meaning in every Blender
        kp.foreach_get(attr, codes[i])
    h.update(codes.tobytes())
    if len(fc.modifiers):
        h.update(repr([sorted((k, np.round(v, 6).tolist() if isinstance(v, (float, tuple)) else v)
                              for k, v in m.items()) for m in read_modifiers(fc)]).encode())


def keys_fingerprint(fcurve_list):
    """A string that changes when anything that shapes the F-curves changes: a key added or
    deleted, any key's frame, value, handles, handle types, interpolation, easing (and its
    back / amplitude / period), key type, the curve's extrapolation, smoothing, mute, modifiers
    (type and settings), a curve added or removed. Floats compared to 1e-6."""
    h = hashlib.sha1()
    for fc in sorted(fcurve_list, key=lambda f: (f.data_path, f.array_index)):
        _curve_bytes(fc, h)
    return h.hexdigest()
