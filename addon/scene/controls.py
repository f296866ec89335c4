"""The controls object of a character: synergy coefficients, weights and activations.

One Empty "<character> Synergist" per character carries animatable custom properties:

- ``synergy_<i>`` (i = 1..N, range 0..c_max_i): the coefficient c_i(t), keyed per trial in one
  Action per trial ("<trial> [<condition>] synergies"), a few Bezier keys whose handles make
  the F-curve the PCHIP curve through the keys (``sim.keys``), reduced from the dense C;
  c_max_i >= 1 is the optimiser's bound (``sim.thesis.optimise.c_max``: where synergy i alone
  saturates its strongest muscle), so Optimise's keys above 1 are kept as the command line's
  (:func:`set_synergy_max`; no clip that changes the motion);
- ``weight_<muscle>_<i>``: W's entry (muscle, i), a constant F-curve (one key) in each Action
  by default; keying it over time gives time-varying synergies W(t);
- ``activation_<muscle>``: a_j(t) = sum_i W_ji(t) c_i(t). Each has a driver (expression
  ``c1*w1 + c2*w2 + ...``, a simple expression so no Python auto-run is needed) reading the
  synergy and weight properties, so it follows any key edit on frame change with no button.
  Drivers are the live value; for the Graph Editor each trial Action also holds a locked,
  baked copy of the activation curves which a depsgraph handler re-bakes after key edits.

The dense C of each trial (at the recording's rate) is stored on its Action as ID properties
(``synergist_dense``), so key reduction can be redone with another tolerance.
Frames: sample k of a trial at rate r Hz sits at scene frame ``frame_start + k * fps / r``.
"""

import json
import re

import bpy
import numpy as np

from ..bridge import fcurves, handlers
from ...errors import SynergistError
from ..props import settings

DENSE_KEY = "synergist_dense"  # on a trial Action: dict with rate_hz, frame_start, n, C (flat)
TRIAL_KEY = "synergist_trial"  # on a trial Action: dict trial, condition, subject, file
HASH_KEY = "synergist_keys_hash"  # on a trial Action: fingerprint of the keys as written
RESULT_KEY = "synergist_result"  # on the controls object: r2/VAF curves, chosen N, W


def synergy_prop(i):
    return f"synergy_{i}"


def weight_prop(muscle, i):
    return f"weight_{muscle}_{i}"


def activation_prop(muscle):
    return f"activation_{muscle}"


def path(prop):
    """The RNA data path of a custom property."""
    return f'["{prop}"]'


def safe_muscle(name):
    """A muscle name usable in property names (letters, digits, underscore)."""
    s = re.sub(r"[^A-Za-z0-9_]", "", str(name).strip().replace(" ", "_"))
    if not s:
        raise SynergistError(f"muscle name {name!r}: needs at least one letter or digit")
    return s


def controls_name(character):
    return f"{character} Synergist"


def muscles_of(obj):
    return [m for m in obj.synergist.muscles.split(",") if m]


def n_of(obj):
    return int(obj.synergist.n_synergies)


def _set_prop(obj, name, value, lo, hi, description):
    if name not in obj.keys():
        obj[name] = float(value)
    ui = obj.id_properties_ui(name)
    ui.update(min=lo, max=hi, soft_min=lo, soft_max=hi, description=description)


def synergy_max(obj, i):
    """The hard upper end of synergy_<i>'s range (1 when the property is missing)."""
    name = synergy_prop(i)
    if name not in obj.keys():
        return 1.0
    return float(obj.id_properties_ui(name).as_dict().get("max", 1.0))


def set_synergy_max(obj, i, hi):
    """Raise synergy_<i>'s range to 0..max(1, ``hi``, its current end) (never lowered: keys and
    drivers already above 1 keep their values); returns the new end."""
    name = synergy_prop(i)
    hi = max(1.0, float(hi), synergy_max(obj, i))
    _set_prop(obj, name, 0.0, 0.0, hi, f"Coefficient c_{i}(t) of synergy {i} (0..{hi:.3g})")
    return hi


def ensure_controls(context, character, muscles, n, W=None):
    """The controls object of ``character`` with properties for ``muscles`` x ``n`` synergies.

    Creates it (an Empty in the scene's collection) if needed; adds missing properties, removes
    those of synergies or muscles no longer used, and (re)installs the activation drivers.
    ``W`` (D x N) sets the properties' static values (the Actions' keys override them) and
    the synergies' ranges 0..c_max_i (``sim.thesis.optimise.c_max`` of W; a range is never
    lowered, :func:`set_synergy_max`).
    """
    from ...sim.thesis.optimise import c_max

    muscles = [safe_muscle(m) for m in muscles]
    if len(set(muscles)) != len(muscles):
        raise SynergistError(f"controls of {character}: duplicate muscle names in {muscles}")
    if n < 1:
        raise SynergistError(f"controls of {character}: N = {n} synergies, need at least 1")
    name = controls_name(character)
    obj = bpy.data.objects.get(name)
    if obj is None or obj.type != "EMPTY":
        obj = bpy.data.objects.new(name, None)
        obj.empty_display_type = "SPHERE"
        obj.empty_display_size = 0.1
        context.scene.collection.objects.link(obj)
    elif obj.name not in context.scene.objects:
        context.scene.collection.objects.link(obj)
    wanted = {synergy_prop(i) for i in range(1, n + 1)}
    wanted |= {weight_prop(m, i) for m in muscles for i in range(1, n + 1)}
    wanted |= {activation_prop(m) for m in muscles}
    for key in list(obj.keys()):
        if re.match(r"^(synergy|weight|activation)_", key) and key not in wanted:
            if obj.animation_data:
                try:
                    obj.driver_remove(path(key))
                except TypeError:
                    pass
            del obj[key]
    for i in range(1, n + 1):
        set_synergy_max(obj, i, 1.0 if W is None else c_max(np.asarray(W, dtype=float)[:, i - 1:i])[0])
        for j, m in enumerate(muscles):
            w = 0.0 if W is None else float(W[j, i - 1])
            _set_prop(obj, weight_prop(m, i), w, 0.0, max(1.0, float(np.ceil(w))),
                      f"Weight of {m} in synergy {i}")
            if W is not None:
                obj[weight_prop(m, i)] = w
    for m in muscles:
        _set_prop(obj, activation_prop(m), 0.0, 0.0, float(n) * 2.0,
                  f"Activation of {m}: sum_i weight_{m}_i * synergy_i (driven)")
    s = obj.synergist
    s.is_controls, s.character, s.muscles, s.n_synergies = True, character, ",".join(muscles), n
    install_activation_drivers(obj)
    settings(context).extract.controls = obj
    return obj


def install_activation_drivers(obj):
    """Drivers activation_<m> = sum_i synergy_i * weight_<m>_i (locked driver F-curves)."""
    muscles, n = muscles_of(obj), n_of(obj)
    for m in muscles:
        p = path(activation_prop(m))
        try:
            obj.driver_remove(p)
        except TypeError:
            pass
        fc = obj.driver_add(p)
        for mod in list(fc.modifiers):
            fc.modifiers.remove(mod)
        drv = fc.driver
        drv.type = "SCRIPTED"
        terms = []
        for i in range(1, n + 1):
            for var_name, prop in ((f"c{i}", synergy_prop(i)), (f"w{i}", weight_prop(m, i))):
                var = drv.variables.new()
                var.name, var.type = var_name, "SINGLE_PROP"
                var.targets[0].id_type = "OBJECT"
                var.targets[0].id = obj
                var.targets[0].data_path = path(prop)
            terms.append(f"c{i}*w{i}")
        drv.expression = " + ".join(terms)
        fc.lock = True
    return obj


def trial_action(obj, trial, condition, subject="", filepath=""):
    """A new Action "<trial> [<condition>] synergies" for the controls object (fake user)."""
    label = f"{trial} [{condition}] synergies" if condition else f"{trial} synergies"
    action = fcurves.new_action(label)
    action.use_fake_user = True
    action[TRIAL_KEY] = {"trial": trial, "condition": condition, "subject": subject, "file": filepath}
    return action


def trial_actions(obj=None):
    """All trial Actions (optionally only those keyed for ``obj``'s synergies), sorted by name."""
    out = []
    for action in bpy.data.actions:
        if TRIAL_KEY not in action.keys():
            continue
        if obj is not None and fcurves.find(action, path(synergy_prop(1)), id_data=obj) is None:
            continue
        out.append(action)
    return sorted(out, key=lambda a: a.name)


def sample_frames(rate_hz, n_samples, scene, frame_start=1.0):
    """Scene frames of samples 0..n-1 recorded at ``rate_hz``."""
    fps = scene.render.fps / scene.render.fps_base
    return frame_start + np.arange(n_samples) * fps / float(rate_hz)


def set_dense(action, C, rate_hz, frame_start=1.0):
    """Store the dense coefficients C (N x T at rate_hz) on the Action."""
    C = np.asarray(C, dtype=np.float64)
    action[DENSE_KEY] = {"rate_hz": float(rate_hz), "frame_start": float(frame_start),
                         "n": int(C.shape[0]), "C": C.ravel().tolist()}


def get_dense(action):
    """(C (N x T), rate_hz, frame_start) stored on the Action, or None."""
    d = action.get(DENSE_KEY)
    if d is None:
        return None
    C = np.array(d["C"], dtype=np.float64).reshape(int(d["n"]), -1)  # a copy, not a view of the ID property
    return C, float(d["rate_hz"]), float(d["frame_start"])


def set_coefficient_keys(controls_obj, action, i, frames, values, c_max=None):
    """Key synergy_<i> in ``action`` at exactly (frames, values) (PCHIP-shaped Bezier keys),
    values within synergy_<i>'s range 0..c_max_i (:func:`synergy_max`); ``c_max`` (the
    optimiser's bound of the c_i) first raises that range to it (:func:`set_synergy_max`), so
    keys up to it are written as they are."""
    from ...sim import keys as simkeys

    hi = synergy_max(controls_obj, i) if c_max is None else set_synergy_max(controls_obj, i, c_max)
    frames = np.asarray(frames, dtype=float)
    values = np.clip(np.asarray(values, dtype=float), 0.0, hi)
    fc = fcurves.ensure(action, path(synergy_prop(i)), group="Synergies", id_data=controls_obj)
    if frames.size == 1:
        return fcurves.write_keys(fc, frames, values)
    left, right = simkeys.bezier_handles(frames, values)
    return fcurves.write_bezier_keys(fc, frames, values, left, right)


def set_weight_keys(controls_obj, action, muscle, i, frames, values):
    """Key weight_<muscle>_<i> in ``action`` (one key = constant; more = time-varying W)."""
    from ...sim import keys as simkeys

    frames = np.atleast_1d(np.asarray(frames, dtype=float))
    values = np.atleast_1d(np.clip(np.asarray(values, dtype=float), 0.0, None))
    fc = fcurves.ensure(action, path(weight_prop(muscle, i)), group="Weights", id_data=controls_obj)
    if frames.size == 1:
        return fcurves.write_keys(fc, frames, values, interpolation="CONSTANT")
    left, right = simkeys.bezier_handles(frames, values)
    return fcurves.write_bezier_keys(fc, frames, values, left, right)


def reduce_coefficients(controls_obj, action, tol):
    """Re-key every synergy_<i> of ``action`` from its dense C with at most ``tol`` error.

    Returns the number of keys per synergy. One key set per curve (each curve reduced alone).
    """
    from ...sim import keys as simkeys

    dense = get_dense(action)
    if dense is None:
        raise SynergistError(f"Action {action.name}: has no dense coefficients to reduce")
    C, rate_hz, frame_start = dense
    frames = sample_frames(rate_hz, C.shape[1], bpy.context.scene, frame_start)
    counts = []
    for i in range(C.shape[0]):
        c = np.clip(C[i], 0.0, 1.0)
        idx = simkeys.reduce_keys(frames, c, float(tol))
        set_coefficient_keys(controls_obj, action, i + 1, frames[idx], c[idx])
        counts.append(int(idx.size))
    mark_written(controls_obj, action)
    return counts


def _synergist_fcurves(controls_obj, action):
    out = []
    for fc in fcurves.all_fcurves(action, controls_obj):
        if fc.data_path.startswith(('["synergy_', '["weight_')):
            out.append(fc)
    return sorted(out, key=lambda f: f.data_path)


def mark_written(controls_obj, action):
    """Remember the keys as written, so a later extraction can tell whether the user edited them."""
    action[HASH_KEY] = fcurves.keys_fingerprint(_synergist_fcurves(controls_obj, action))
    _generation[0] += 1


def is_edited(controls_obj, action):
    """True when the Action's synergy or weight curves differ in anything from what Synergist
    wrote (``fcurves.keys_fingerprint``: key values and frames, handles, handle types,
    interpolation, easing, extrapolation, modifiers, keys or curves added or deleted)."""
    return action.get(HASH_KEY) != fcurves.keys_fingerprint(_synergist_fcurves(controls_obj, action))


def _curve_or_value(obj, action, prop, frames):
    fc = fcurves.find(action, path(prop), id_data=obj) if action is not None else None
    if fc is None or len(fc.keyframe_points) == 0:
        return np.full(frames.size, float(obj.get(prop, 0.0)))
    if len(fc.keyframe_points) == 1:
        return np.full(frames.size, float(fc.keyframe_points[0].co[1]))
    return fcurves.evaluate(fc, frames)


def sample_synergies(controls_obj, frames, action=None):
    """Evaluate the synergy model at scene ``frames`` from the (active) Action's F-curves.

    Returns (muscles, W (T x D x N), C (N x T)); W is time-varying where weights are keyed.
    Properties without an F-curve contribute their static value.
    """
    frames = np.atleast_1d(np.asarray(frames, dtype=float))
    action = action or fcurves.active_action(controls_obj)
    muscles, n = muscles_of(controls_obj), n_of(controls_obj)
    if not muscles or n < 1:
        raise SynergistError(f"{controls_obj.name}: not a Synergist controls object (no muscles/synergies)")
    C = np.stack([_curve_or_value(controls_obj, action, synergy_prop(i), frames) for i in range(1, n + 1)])
    W = np.empty((frames.size, len(muscles), n))
    for j, m in enumerate(muscles):
        for i in range(1, n + 1):
            W[:, j, i - 1] = _curve_or_value(controls_obj, action, weight_prop(m, i), frames)
    return muscles, W, C


def activations(controls_obj, frames, action=None):
    """(muscles, A (D x T)) with a_j(t) = sum_i W_ji(t) c_i(t) at scene ``frames``."""
    muscles, W, C = sample_synergies(controls_obj, frames, action)
    return muscles, np.einsum("tdn,nt->dt", W, C)


def action_frames(action, controls_obj=None):
    """Integer scene frames spanned by the Action's synergy keys (first..last)."""
    lo, hi = action.frame_range
    return np.arange(int(np.floor(lo)), int(np.ceil(hi)) + 1, dtype=float)


_VIEW_HASH = "synergist_view_hash"


def bake_activation_view(controls_obj, action, force=False):
    """Write locked F-curves activation_<m> into ``action``: the Graph Editor view of a_j(t).

    Skipped when the synergy and weight keys have not changed since the last bake. The driver
    on each activation property stays the live value; this is its picture over the trial.
    """
    fp = fcurves.keys_fingerprint(_synergist_fcurves(controls_obj, action))
    if not force and action.get(_VIEW_HASH) == fp:
        return False
    frames = action_frames(action)
    muscles, A = activations(controls_obj, frames, action)
    for j, m in enumerate(muscles):
        fc = fcurves.ensure(action, path(activation_prop(m)), group="Activations (view)",
                            id_data=controls_obj)
        fc.lock = False
        fcurves.write_keys(fc, frames, A[j], interpolation="LINEAR")
        fc.lock = True
    action[_VIEW_HASH] = fp
    return True


def set_result(controls_obj, result):
    """Store the extraction summary (JSON-able dict) on the controls object."""
    controls_obj[RESULT_KEY] = json.dumps(result)


def get_result(controls_obj):
    raw = controls_obj.get(RESULT_KEY) if controls_obj is not None else None
    return json.loads(raw) if raw else None


def find_controls(context):
    obj = settings(context).extract.controls
    if obj is not None and obj.synergist.is_controls:
        return obj
    return next((o for o in context.scene.objects if o.synergist.is_controls), None)


# Re-bake the activation view after key edits (Graph Editor, panel), without a button.
_busy = False
_generation = [0]  # bumped whenever an Action changes (the panels' caches key on it)


def actions_generation():
    """A counter that changes whenever an Action was updated (edits, extraction, optimisation)."""
    return _generation[0]


@bpy.app.handlers.persistent
def _on_depsgraph_update(scene, depsgraph):
    global _busy
    if _busy:
        return
    touched = {u.id.original.name for u in depsgraph.updates if isinstance(u.id, bpy.types.Action)}
    if not touched:
        return
    _generation[0] += 1
    _busy = True
    try:
        for obj in scene.objects:
            if not obj.synergist.is_controls:
                continue
            action = fcurves.active_action(obj)
            if action is not None and action.name in touched and TRIAL_KEY in action.keys():
                bake_activation_view(obj, action)
    except Exception as exc:  # a handler must never break Blender's update loop
        print(f"Synergist: activation view not updated: {exc}")
    finally:
        _busy = False


def register():
    handlers.add("depsgraph_update_post", _on_depsgraph_update)


def unregister():
    handlers.remove("depsgraph_update_post", _on_depsgraph_update)

