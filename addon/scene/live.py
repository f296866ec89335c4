"""Live simulation: editing a c_i key or a weight re-simulates the clip and updates the rig.

A ``depsgraph_update_post`` handler computes a cheap fingerprint of the controls object's
active Action (every synergy/weight key's frame, value and handles, one foreach_get per
curve) and, when it changed, re-simulates synchronously: the static inputs (mapping, model,
target, q0) are gathered once and cached, so an update is sample W(t), C -> a MuJoCo rollout
resumed at the last checkpoint before the first changed excitation (``sim.resume``: the frames
before the edited key's support keep the previous update's states and rig poses; the result
equals a full re-simulation) -> rewrite the sim Action's keys in place (foreach_set). The handler's
own writes change only the sim Action, so they do not retrigger it. Debounce: in the UI the
handler only schedules one ``bpy.app.timers`` call 20 ms later (several edits in a drag
coalesce into one update); headless (no timers run) it updates at once.

The shown frame first (in the UI; ``shown_first``): an arm whose room can stop its rollout
early (MyoArm: ``until``) simulates only up to the scene's current frame, poses and keys it
(the later frames keep the last update's keys), and a timer :data:`FINISH_AFTER_S` after the
last edit goes on from there to the clip's end: while a key is dragged the viewport follows at
the cost of the frames up to the one shown, and the whole clip catches up when the drag
pauses; the finished clip equals a full re-simulation. Disabling live mode or saving the file
finishes it at once.
"""

import time

import bpy
from bpy.app.handlers import persistent

from . import controls as ctl, simulate as simulate_scene
from .arms import arm_room
from ..bridge import fcurves, handlers
from ...errors import SynergistError
from ..props import settings

DEBOUNCE_S = 0.02
FINISH_AFTER_S = 0.15  # the rest of the clip after the shown frame: once the edits pause this long (s)

_state = {"enabled": False, "scene": None, "fingerprint": None, "static": None, "pending": False,
          "busy": False, "error": "", "out": None, "resume": True, "inp": None}


def fingerprint(controls_obj):
    """Fingerprint (str) of the synergy and weight keys of the controls' active Action and of
    the synergy/weight properties that have no F-curve (their static values count too)."""
    action = fcurves.active_action(controls_obj)
    curves = [] if action is None else [fc for fc in fcurves.all_fcurves(action, controls_obj)
              if fc.data_path.startswith(('["synergy_', '["weight_'))]
    keyed = {fc.data_path for fc in curves}
    static = sorted((k, round(float(controls_obj[k]), 6)) for k in controls_obj.keys()
                    if k.startswith(("synergy_", "weight_")) and f'["{k}"]' not in keyed)
    curves.sort(key=lambda f: (f.data_path, f.array_index))
    return f"{getattr(action, 'name', '')}:{fcurves.keys_fingerprint(curves)}:{static!r}"


def _static_inputs(scene):
    inp = simulate_scene.gather(scene)
    return arm_room(inp).simulate.static_inputs(inp)  # (inputs, a compiled model or None)


def _partial(out):
    run = getattr(out, "run", None)
    return run is not None and not run.complete


def update_now(scene, force=False, shown_first=None, finishing=False):
    """Re-simulate if the controls' keys changed (or ``force``); ``finishing``: also when they
    did not but the last update stopped at the shown frame (:func:`finish`). ``shown_first``
    (default: in the UI, not headless): simulate up to the scene's current frame only and
    schedule the rest (module doc). Returns the update time in ms, or None when nothing
    changed (our own key writes retrigger the depsgraph handler: those calls end here)."""
    t0 = time.perf_counter()
    shown_first = (not bpy.app.background) if shown_first is None else bool(shown_first)
    controls = simulate_scene.find_controls(scene)
    fp = fingerprint(controls)
    unchanged = fp == _state["fingerprint"] and _state["static"] is not None
    if not force and unchanged and not (finishing and _partial(_state["out"])):
        return None
    if finishing:
        shown_first = False
    if _state["static"] is None or _state["scene"] != scene.name:
        _state["static"], _state["scene"], _state["out"], _state["inp"] = _static_inputs(scene), scene.name, None, None
    static, model = _state["static"]
    if unchanged and _state["inp"] is not None:  # finishing the clip: the same synergies
        inp = _state["inp"]
    else:
        muscles, W, C = ctl.sample_synergies(controls, static.sim_frames)
        inp = arm_room(static).simulate.with_synergies(scene, static, muscles, W, C)
    previous = _state["out"] if _state["resume"] else None
    until = None
    if shown_first and previous is not None:
        until = int(min(max(scene.frame_current - scene.frame_start, 0), scene.frame_end - scene.frame_start))
    out = simulate_scene.compute(inp, model=model, previous=previous, until=until)
    simulate_scene.apply(scene, inp, out, rebuild=False)
    _state["fingerprint"], _state["out"], _state["inp"] = fp, out, inp
    ms = (time.perf_counter() - t0) * 1000.0
    if not unchanged or force:  # the panel's figure: edit -> the rig updated (not the clip's finishing)
        settings(scene).sim.live_ms = ms
    if _partial(out):
        _schedule_finish()
    return ms


def finish(scene):
    """Simulate the rest of the clip after a shown-frame-first update (at once); returns the
    time in ms, or None when the clip was complete."""
    if not _partial(_state["out"]):
        return None
    return update_now(scene, finishing=True)


def _schedule_finish():
    if bpy.app.background:  # no timers run headless: whoever asked for the shown frame first calls finish()
        return
    if bpy.app.timers.is_registered(_finish_tick):
        bpy.app.timers.unregister(_finish_tick)  # the edits go on: wait for them to pause
    bpy.app.timers.register(_finish_tick, first_interval=FINISH_AFTER_S)


def _finish_tick():
    scene = bpy.data.scenes.get(_state["scene"] or "")
    if scene is not None and _state["enabled"] and not _state["busy"]:
        _safe_update(scene, finish_only=True)
    return None


def _tick():
    _state["pending"] = False
    scene = bpy.data.scenes.get(_state["scene"] or "") or bpy.context.scene
    _safe_update(scene)
    return None


def _safe_update(scene, finish_only=False):
    if _state["busy"]:
        return
    _state["busy"] = True
    try:
        finish(scene) if finish_only else update_now(scene)
        _state["error"] = ""
    except SynergistError as exc:  # keep the handler alive; the panel shows the error
        _state["error"] = " ".join(str(exc).split())
    finally:
        _state["busy"] = False


@persistent
def on_depsgraph_update(scene, depsgraph=None):
    if not _state["enabled"] or _state["busy"]:
        return
    if bpy.app.background:
        _safe_update(scene)
    elif not _state["pending"]:
        _state["pending"] = True
        _state["scene"] = scene.name
        bpy.app.timers.register(_tick, first_interval=DEBOUNCE_S)


def enable(scene):
    """Start live updates for ``scene`` (first update at once)."""
    _state.update(enabled=True, scene=scene.name, fingerprint=None, static=None, error="")
    handlers.add("depsgraph_update_post", on_depsgraph_update)
    _safe_update(scene)


def disable(finish_first=True):
    """Stop live updates; a clip simulated up to the shown frame only is finished first
    (``finish_first``; not when another file was loaded: its scenes are not the update's)."""
    scene = bpy.data.scenes.get(_state["scene"] or "") if _state["enabled"] and finish_first else None
    if scene is not None and _partial(_state["out"]):
        _safe_update(scene, finish_only=True)
    if bpy.app.timers.is_registered(_finish_tick):
        bpy.app.timers.unregister(_finish_tick)
    _state.update(enabled=False, static=None, fingerprint=None, inp=None, out=None)
    handlers.remove("depsgraph_update_post", on_depsgraph_update)


def invalidate():
    """Forget the cached static inputs (after the mapping, model or target changed)."""
    _state["static"] = None
    _state["fingerprint"] = None
    _state["inp"] = None


def last_error():
    return _state["error"]


def last_output():
    """The last live update's output (its room's SimOutput / MyoOutput, with ``run``), or None."""
    return _state["out"]


def set_resume(on):
    """Live updates resume the last rollout where the excitations first changed (True, the
    default) or re-simulate the whole clip (False: the old way, for bench/live_myoarm.py)."""
    _state["resume"], _state["out"] = bool(on), None


@persistent
def on_save_pre(*_args):
    """The file keeps the whole clip: a shown-frame-first update is finished before saving."""
    scene = bpy.data.scenes.get(_state["scene"] or "") if _state["enabled"] else None
    if scene is not None and _partial(_state["out"]):
        _safe_update(scene, finish_only=True)


@persistent
def on_load_post(*_args):
    """A newly loaded file: drop the cached inputs; resume live mode if the file had it on."""
    disable(finish_first=False)
    scene = bpy.context.scene
    if scene is not None and getattr(scene, "synergist_sim", None) is not None and settings(scene).sim.live:
        enable(scene)


def register():
    handlers.add("load_post", on_load_post)
    handlers.add("save_pre", on_save_pre)


def unregister():
    disable()
    handlers.remove("load_post", on_load_post)
    handlers.remove("save_pre", on_save_pre)
