"""Throw to Target (issue 13 item 2): new c_i keys for a task goal, the arm re-simulated and baked,
and the ball's flight baked from the release.

The job steps (addon/jobs.py):

- :func:`gather` (main thread): the scene's simulation inputs on its arm (``simulate.gather``:
  W, the sampled c_i and the arm's own inputs), the goal from the Optimisation settings
  (``throw_goal``: the target Empty's world location, a release speed in m/s, or a change in
  percent of the current one), the release frame (0: the hand-speed peak), the hand bone (the
  arm room's ``hand_bone``);
- :func:`compute` (worker, bpy-free): ``sim.direct.direct`` on the throw the arm's room binds
  (``throw_arm`` of addon/scene/arms/<arm>/throw.py, looked up by ``arms.arm_room``: the thesis
  arm's model, q0, qd0; MyoArm's Simulate model on the rig's thorax, the controls' rows through
  its muscle map), the target and the result's points moved between the model's world and the
  scene's by the room's shift (zero for the thesis arm);
- :func:`apply` (main thread): the controls' trial Action is stashed as a backup Action
  (``backups.stash``), the new c_i keys are written (``controls.set_coefficient_keys``: the
  PCHIP-shaped keys Blender evaluates as the optimiser's curves), the arm is re-simulated and
  baked (``simulate.simulate_scene``), and the ball is baked: an object "<rig> ball" (a UV
  sphere) holding a Child Of constraint "Hold" on the hand bone whose influence is keyed 1 up to
  the release frame and 0 after (CONSTANT), its location keyed at the bone's tail in the bone's
  space while held and, after the release, along the drag-free flight (``sim.ballistics.flight``,
  g = 9.81 m/s^2) from the rig's evaluated hand at release with the model's release velocity,
  down to the landing height (the target's height, else z = 0), in world space (a new Action
  "<rig> ball throw" each time; the previous one is stashed first). An Empty "<rig> landing"
  marks the landing point. The report (goal, achieved, errors, landing) is
  ``scene.synergist_sim.throw_report``; the panel draws :func:`report_lines`.

Frames: the thesis arm is built in world space from the rig (``armature.description_from_rig``),
so the model's hand site is the hand bone's tail in the world while the rig moves only on its
hinges; MyoArm keeps its own segment lengths and poses the rig by rotations. :func:`apply`
measures the rig's hand at release against the model's (``hand_offset_m`` in the report: a rig
whose rest pose is not the thesis arm's hanging down, a target Action whose other channels move
the arm, or MyoArm's segments, show it there, and the baked landing differs from the model's by
about as much). A failed or cancelled compute changes nothing: only :func:`apply` writes.
"""

import json
from collections import namedtuple

import numpy as np

from ...errors import SynergistError
from ..jobs import as_progress
from ..props import settings

THROW_OP = "Throw to Target"
HOLD = "Hold"  # the ball's Child Of constraint on the hand bone
BALL_KEY = "synergist_ball"  # on the ball object / landing Empty made here: {"rig": name}
BALL_RADIUS_M = 0.037  # a baseball

ThrowInputs = namedtuple("ThrowInputs", "kind sim W goal target_m release_sample action_name frame_start "
                                        "frames_per_sample hand_bone max_iter threads")
ThrowInputs.__doc__ = ("kind: the arm; sim: its Simulate inputs; W (rows x N) constant weights; goal dict "
                       "(kind TARGET / SPEED / PERCENT, value); target_m (3,) m world or None; release_sample "
                       "(sample index or None); "
                       "action_name the controls' trial Action; frame_start and frames_per_sample map samples "
                       "to scene frames; hand_bone name; max_iter, threads of the solver.")


def room(of):
    """``throw`` of addon/scene/arms/<arm>/ for the arm of ``of`` (``arms.stages.stage``)."""
    from .arms.stages import stage

    return stage(of, "throw")


def gather(scene):
    """The Throw to Target inputs from the scene (main thread)."""
    import bpy

    from . import simulate as simulate_scene
    from ..bridge import fcurves
    from ..props import preferences

    s = settings(scene).sim
    kind = s.model
    inp = simulate_scene.gather(scene)
    obj = bpy.data.objects[inp.controls_name]
    action = fcurves.active_action(obj)
    if action is None:
        raise SynergistError(f"{obj.name}: has no active Action with synergy curves")
    W = np.asarray(inp.W, dtype=float)
    if np.abs(W - W[:1]).max() > 1e-9:
        raise SynergistError(f"{obj.name}: weights keyed over time (W(t)); {THROW_OP} needs constant weights")
    fps = scene.render.fps / scene.render.fps_base
    fs = float(scene.frame_start)
    per_sample = fps / inp.rate_hz
    target = None
    if s.throw_goal == "TARGET":
        empty = s.throw_target
        if empty is None:
            raise SynergistError(f"{THROW_OP}: pick the target Empty (Optimisation > Throw to Target)")
        ev = empty.evaluated_get(bpy.context.evaluated_depsgraph_get())  # its current world place
        target = np.array(ev.matrix_world.translation, dtype=float)
        goal = {"kind": "TARGET", "value": target.tolist(), "object": empty.name}
    elif s.throw_goal == "SPEED":
        goal = {"kind": "SPEED", "value": float(s.throw_speed_m_s)}
    else:
        goal = {"kind": "PERCENT", "value": float(s.throw_speed_percent)}
    rel = None
    if s.throw_release_frame > 0:
        rel = int(round((s.throw_release_frame - fs) / per_sample))
        if not 1 <= rel < inp.C.shape[1]:
            raise SynergistError(f"{THROW_OP}: release frame {s.throw_release_frame} is outside the simulated "
                                 f"frames {scene.frame_start + per_sample:g}-{inp.sim_frames[-1]:g}")
    return ThrowInputs(kind, inp, W[0], goal, target, rel, action.name, fs, per_sample,
                       room(kind).hand_bone(inp), int(s.throw_max_iter), preferences.worker_threads())


def goals_of(inp, shift=(0.0, 0.0, 0.0)):
    """The ``sim.direct.Goals`` of :func:`gather`'s inputs; a target in the model's world (scene =
    model + ``shift``, m)."""
    from ...sim import direct

    g = inp.goal
    if g["kind"] == "TARGET":
        return direct.Goals(target_m=tuple(float(x) for x in np.asarray(g["value"], dtype=float) - shift),
                            release_frame=inp.release_sample)
    if g["kind"] == "SPEED":
        return direct.Goals(release_speed_m_s=float(g["value"]), release_frame=inp.release_sample)
    return direct.Goals(release_speed_factor=1.0 + float(g["value"]) / 100.0, release_frame=inp.release_sample)


def compute(inp, progress=None):
    """``sim.direct.direct`` on the throw of the scene's arm (bpy-free); returns its DirectResult.
    Raises errors.Cancelled when ``progress`` is cancelled."""
    from ...sim import direct

    progress = as_progress(progress)
    progress(0.0, "directing the throw")
    arm, W, shift = room(inp.kind).throw_arm(inp.sim, inp.W, inp.threads)
    progress.check()
    res = direct.direct(arm, W, inp.sim.C, goals_of(inp, shift),
                        direct.DirectSettings(max_iter=inp.max_iter, threads=inp.threads),
                        progress=progress, cancel=progress.cancelled)
    progress(1.0, "done")
    return in_scene(res, shift)


def in_scene(res, shift):
    """``res`` with its points (release position, landing; goal, original and achieved) moved from
    the model's world into the scene's: scene = model + ``shift`` (3,) m."""
    shift = np.asarray(shift, dtype=float)
    for d in (res.goal, res.original, res.achieved):
        for key in ("release_position_m", "landing_m"):
            if key in d:
                d[key] = [float(x) for x in np.asarray(d[key], dtype=float) + shift]
    return res


def flight_from(p0_m, v0_m_s, land_z_m, rate_hz):
    """The ball's drag-free flight (``sim.ballistics.flight``) from ``p0_m`` with ``v0_m_s``
    down to ``land_z_m``, sampled about every 1 / ``rate_hz`` s: a ``Flight`` (t from the release)."""
    from ...sim import ballistics

    t_land = ballistics.landing_time(p0_m, v0_m_s, land_z_m)
    if not np.isfinite(t_land):
        raise SynergistError(f"{THROW_OP}: the ball released at height {p0_m[2]:.3f} m never comes down "
                             f"through z = {land_z_m:.3f} m")
    return ballistics.flight(p0_m, v0_m_s, land_z_m, samples=max(int(np.ceil(t_land * rate_hz)), 1) + 1)


def _sample_frames(inp, samples):
    return inp.frame_start + np.asarray(samples, dtype=float) * inp.frames_per_sample


def write_curves(obj, action, inp, res):
    """The new c_i keys (scene frames) into ``action`` (the optimiser's PCHIP keys)."""
    from . import controls as ctl

    frames = _sample_frames(inp, res.key_frames)
    for i in range(res.key_values.shape[0]):
        ctl.set_coefficient_keys(obj, action, i + 1, frames, res.key_values[i])


def _ball_object(scene, rig):
    """The ball made by an earlier throw of ``rig`` (reused), or a new UV sphere."""
    import bpy
    import bmesh

    name = f"{rig.name} ball"
    ob = bpy.data.objects.get(name)
    if ob is not None and ob.get(BALL_KEY, {}).get("rig") == rig.name:
        if ob.name not in scene.objects:
            scene.collection.objects.link(ob)
        return ob
    mesh = bpy.data.meshes.new(name)
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=16, v_segments=8, radius=BALL_RADIUS_M)
    bm.to_mesh(mesh)
    bm.free()
    ob = bpy.data.objects.new(name, mesh)
    ob[BALL_KEY] = {"rig": rig.name}
    scene.collection.objects.link(ob)
    return ob


def _landing_empty(scene, rig, landing):
    import bpy

    name = f"{rig.name} landing"
    ob = bpy.data.objects.get(name)
    if ob is None or ob.type != "EMPTY" or ob.get(BALL_KEY, {}).get("rig") != rig.name:
        ob = bpy.data.objects.new(name, None)
        ob.empty_display_type = "SPHERE"
        ob.empty_display_size = 0.1
        ob[BALL_KEY] = {"rig": rig.name}
    if ob.name not in scene.objects:
        scene.collection.objects.link(ob)
    ob.location = [float(x) for x in landing]
    return ob


def bake_ball(scene, rig, inp, f_rel, flight):
    """Bake the ball: held by the hand bone up to the release scene frame ``f_rel`` (Child Of
    "Hold", influence 1), then free along ``flight`` (a ``sim.ballistics.Flight`` from the hand
    at release; influence 0, keyed world locations). Returns (ball object, its new Action,
    landing scene frame)."""
    import bpy
    import mathutils

    from . import backups
    from ..bridge import fcurves

    ball = _ball_object(scene, rig)
    hold = ball.constraints.get(HOLD)
    if hold is None or hold.type != "CHILD_OF":
        hold = ball.constraints.new("CHILD_OF")
        hold.name = HOLD
    hold.target, hold.subtarget = rig, inp.hand_bone
    hold.set_inverse_pending = False
    hold.inverse_matrix = mathutils.Matrix.Identity(4)  # the ball's location is in the bone's space while held
    name = f"{rig.name} ball throw"
    old = fcurves.active_action(ball) or bpy.data.actions.get(name)
    if old is not None and not backups.is_backup(old):
        backups.stash(old, THROW_OP, ball.id_type)
    action = fcurves.fresh_action(name, ball)
    fps = scene.render.fps / scene.render.fps_base
    held = np.array([inp.frame_start, f_rel])
    free = f_rel + np.asarray(flight.t[1:], dtype=float) * fps
    length = float(rig.pose.bones[inp.hand_bone].length)
    # the hand bone's tail in the bone's space while held, then the world path
    loc = np.vstack([np.tile([0.0, length, 0.0], (2, 1)), flight.path_m[1:]])
    frames = np.concatenate([held, free])
    interp = ["CONSTANT", "CONSTANT"] + ["LINEAR"] * free.size
    for k in range(3):
        fc = fcurves.ensure(action, "location", k, group="Ball", id_data=ball)
        fcurves.write_keys(fc, frames, loc[:, k], interpolation=interp, handles="VECTOR")
    fc = fcurves.ensure(action, f'constraints["{HOLD}"].influence', 0, group="Ball", id_data=ball)
    fcurves.write_keys(fc, [held[0], held[-1], free[0]], [1.0, 1.0, 0.0], interpolation="CONSTANT")
    fcurves.assign(ball, action)
    return ball, action, float(free[-1])


def evaluated_world(scene, frame, obj, bone=None):
    """World position (3,) m of ``obj`` (or of ``bone``'s tail) evaluated at scene ``frame``
    (fractional frames allowed); the scene's current frame is restored."""
    import bpy

    current = (scene.frame_current, scene.frame_subframe)
    whole = int(np.floor(frame))
    scene.frame_set(whole, subframe=float(frame - whole))
    try:
        ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        if bone is None:
            return np.array(ev.matrix_world.translation, dtype=float)
        return np.array(ev.matrix_world @ ev.pose.bones[bone].tail, dtype=float)
    finally:
        scene.frame_set(current[0], subframe=current[1])


def apply(scene, inp, res):
    """Write the result (main thread): backup, new c_i keys, re-simulation and bake, the ball
    and the landing Empty, the report. Returns the report dict.

    The ball leaves from the re-simulated rig's hand (its evaluated tail at the release frame)
    with the model's release velocity; ``landing_m`` is where that ball lands (the baked one).
    On a rig that moves as the model does they are the model's (``achieved``); otherwise the
    difference is ``hand_offset_m`` (e.g. the target Action's other channels moving the arm)."""
    import bpy

    from . import backups, simulate as simulate_scene

    obj = bpy.data.objects[inp.sim.controls_name]
    rig = bpy.data.objects[inp.sim.rig_name]
    action = bpy.data.actions[inp.action_name]
    backup = backups.stash(action, THROW_OP, obj.id_type)
    write_curves(obj, action, inp, res)  # user edits from now on (not mark_written), as Optimise
    sim_action, sim_out = simulate_scene.simulate_scene(scene)
    f_rel = float(_sample_frames(inp, [res.release_frame])[0])
    hand = evaluated_world(scene, f_rel, rig, inp.hand_bone)
    land_z = float(res.achieved.get("landing_z_m", 0.0))
    flight = flight_from(hand, np.asarray(res.achieved["release_velocity_m_s"], dtype=float), land_z,
                         inp.sim.rate_hz)
    ball, ball_action, f_land = bake_ball(scene, rig, inp, f_rel, flight)
    landing = _landing_empty(scene, rig, flight.landing_m)
    report = res.report()
    report.update(
        goal_input=inp.goal, landing_m=[float(x) for x in flight.landing_m], flight_time_s=float(flight.time_s),
        release_scene_frame=f_rel, landing_scene_frame=f_land, backup=backup.name, ball=ball.name,
        ball_action=ball_action.name, landing_object=landing.name, sim_action=sim_action.name,
        hand_offset_m=float(np.linalg.norm(hand - np.asarray(res.achieved["release_position_m"]))),
        r2_sim={k: float(v) for k, v in (sim_out.r2 or {}).items()}, scene_frame_end=int(scene.frame_end))
    if "landing_m" in res.goal:
        report["landing_scene_error_m"] = float(np.linalg.norm(flight.landing_m - np.asarray(res.goal["landing_m"])))
    settings(scene).sim.throw_report = json.dumps(report)
    return report


def throw_scene(scene, progress=None):
    """Gather, compute and apply synchronously (headless). Returns the report dict."""
    inp = gather(scene)
    return apply(scene, inp, compute(inp, progress))


def report_lines(report):
    """The panel's lines for a report dict (goal, achieved, errors, landing)."""
    if not report:
        return []
    g, a, e = report.get("goal", {}), report.get("achieved", {}), report.get("errors", {})
    lines = []
    if "release_speed_m_s" in g:
        lines.append(f"speed goal {g['release_speed_m_s']:.3f} m/s, achieved {a['release_speed_m_s']:.3f} "
                     f"({100 * e.get('release_speed_relative', 0.0):+.2f} %)")
    else:
        lines.append(f"speed {a.get('release_speed_m_s', float('nan')):.3f} m/s "
                     f"(was {report.get('original', {}).get('release_speed_m_s', float('nan')):.3f})")
    if "release_height_m" in g:
        lines.append(f"height goal {g['release_height_m']:.3f} m, achieved {a['release_height_m']:.3f} m")
    else:
        lines.append(f"release height {a.get('release_height_m', float('nan')):.3f} m "
                     f"at frame {report.get('release_scene_frame', float('nan')):g}")
    if "landing_m" in g:
        lines.append("target {:.2f} {:.2f} {:.2f} m, error {:.3f} m (model), {:.3f} m (scene)".format(
            *g["landing_m"], e["landing_m"], report.get("landing_scene_error_m", float("nan"))))
    land = report.get("landing_m")
    if land:
        lines.append("landing {:.3f} {:.3f} {:.3f} m".format(*land))
    if report.get("hand_offset_m", 0.0) > 0.005:
        lines.append(f"rig hand {report['hand_offset_m']:.3f} m off the model's hand at release")
    if report.get("landing_scene_frame", 0) > report.get("scene_frame_end", float("inf")):
        lines.append(f"lands at frame {report['landing_scene_frame']:.0f}, after the scene's end")
    lines.append(f"{report.get('message', '')}, {report.get('seconds', 0.0):.1f} s")
    return lines
