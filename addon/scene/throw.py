"""Throw to Target (issue 13 item 2, issue 18 item 4): new c_i keys for a task goal, checked on
the rig's hand in the scene before anything is written, the arm re-simulated and baked, and the
ball's flight baked from the release.

The job steps (addon/jobs.py), gather -> compute -> check -> apply:

- :func:`gather` (main thread, reads only): the scene's simulation inputs on its arm, the goal
  (the target Empty's world location, a release speed in m/s, or a change in percent), the
  release frame (``throw_release_frame``, else a timeline marker "release", else the recorded
  release: the hand-speed peak of the
  target Action's evaluated hand bone inside the clip, :func:`release_frame`), the tolerance
  (``throw_tolerance_m``, default 0.5 m) and, where the arm's room has one (the thesis arm), the
  rig's hand in the scene (``scene_hand``: the mapped chain evaluated under the target Action at
  the release frame and the frames either side, posed by the arm's hinge angles);
- :func:`compute` (worker, bpy-free): ``sim.direct.direct`` with the goals measured on that hand;
  the heading turned about the vertical through the shoulder so the throw faces the target (at
  most ``MAX_TURN_DEG``, else a one-line refusal naming the angle); the new curves re-simulated
  over the clip and the ball's drag-free flight (g = 9.81 m/s^2) from the baked hand at release,
  its velocity by central differences of the frames either side; re-aimed up to
  ``OUTER_ROUNDS`` times; :func:`check` refuses (one line with the miss in m) a landing outside
  the tolerance, so a failed throw changes nothing. MyoArm (no ``scene_hand``) is checked on the
  model's hand shifted into the scene (``scene_shift``);
- :func:`apply` (main thread): the controls' trial Action stashed as a backup, the new c_i keys,
  the checked simulation baked (and the heading turn keyed on the rig's root bones in the sim
  Action), the ball "<rig> ball" (Child Of "Hold" on the hand bone up to the release, then keyed
  world positions at every scene frame of the flight, none after the scene's end), an Empty
  "<rig> landing", the report (``scene.synergist_sim.throw_report``, every number finite).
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

MAX_TURN_DEG = 90.0  # the most the character's heading is turned to face the target
OUTER_ROUNDS = 4  # re-aims of the solve at the rig's exact landing (module doc)

ThrowInputs = namedtuple("ThrowInputs", "kind sim W goal target_m release_sample action_name frame_start "
                                        "frames_per_sample hand_bone max_iter threads release_frame hand "
                                        "tolerance_m target_object")
ThrowInputs.__doc__ = ("kind: the arm; sim: its Simulate inputs; W (rows x N) constant weights; goal dict "
                       "(kind TARGET / SPEED / PERCENT, value); target_m (3,) m world or None; release_sample "
                       "(the sample index of the release); "
                       "action_name the controls' trial Action; frame_start and frames_per_sample map samples "
                       "to scene frames; hand_bone name; max_iter, threads of the solver; release_frame the "
                       "release scene frame (whole); hand the arm room's rig hand in the scene (thesis arm: "
                       "``RigHand``) or None (the model's hand); tolerance_m (m) the landing tolerance; "
                       "target_object the target Empty's name or ''.")
ThrowResult = namedtuple("ThrowResult", "direct sim_out turn_rad pivot_m release_m velocity_m_s landing_m miss_m "
                                        "rounds seconds")
ThrowResult.__doc__ = ("direct: the ``sim.direct.DirectResult``; sim_out the arm's Simulate output of the new curves "
                       "(what apply bakes); turn_rad the heading turn about the vertical through pivot_m (3,) m; "
                       "release_m, velocity_m_s (3,) the ball at release in the scene; landing_m (3,) m where it "
                       "comes down through the landing height; miss_m its distance to the target (None without one); "
                       "rounds of the solve; seconds (s).")


def room(of):
    """``throw`` of addon/scene/arms/<arm>/ for the arm of ``of`` (``arms.stages.stage``)."""
    from .arms.stages import stage

    return stage(of, "throw")


def gather(scene):
    """The Throw to Target inputs from the scene (main thread). Reads only: the target Action is
    shown on the rig while its frames are evaluated, then the rig's Action and the scene frame
    are put back."""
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
    target, target_name = None, ""
    if s.throw_goal == "TARGET":
        empty = s.throw_target
        if empty is None:
            raise SynergistError(f"{THROW_OP}: pick the target Empty (Optimisation > Throw to Target)")
        ev = empty.evaluated_get(bpy.context.evaluated_depsgraph_get())  # its current world place
        target, target_name = np.array(ev.matrix_world.translation, dtype=float), empty.name
        goal = {"kind": "TARGET", "value": target.tolist(), "object": empty.name}
    elif s.throw_goal == "SPEED":
        goal = {"kind": "SPEED", "value": float(s.throw_speed_m_s)}
    else:
        goal = {"kind": "PERCENT", "value": float(s.throw_speed_percent)}
    rig = bpy.data.objects[inp.rig_name]
    arm_room = room(kind)
    hand_bone = arm_room.hand_bone(inp)
    source = bpy.data.actions.get(inp.target_name) if inp.target_name else None
    f_rel = release_frame(scene, rig, source, hand_bone, int(s.throw_release_frame) or marked_release(scene),
                          inp, per_sample)
    rel = int(round((f_rel - fs) / per_sample))
    hand = None
    if hasattr(arm_room, "scene_hand"):  # the rig's hand in the scene, posed by the arm's angles
        frames = [f_rel - 1, f_rel, f_rel + 1]
        samples = sample_rig(scene, rig, source, frames, arm_room.chain_sample(inp))
        hand = arm_room.scene_hand(inp, frames, samples, float(rig.pose.bones[hand_bone].length), fps)
    return ThrowInputs(kind, inp, W[0], goal, target, rel, action.name, fs, per_sample, hand_bone,
                       int(s.throw_max_iter), preferences.worker_threads(), f_rel, hand,
                       float(s.throw_tolerance_m), target_name)


def sample_rig(scene, rig, action, frames, fn):
    """``[fn(evaluated rig)]`` at each whole scene frame of ``frames``, with ``action`` (or the rig's
    own, when None) shown on the rig meanwhile; the rig's Action and slot and the scene's frame are
    put back (main thread)."""
    import bpy

    from ..bridge import fcurves

    ad = rig.animation_data
    had = ad is not None
    prev = ad.action if had else None
    prev_slot = getattr(ad, "action_slot", None) if had else None
    swap = action is not None and prev != action
    current = (scene.frame_current, scene.frame_subframe)
    try:
        if swap:
            fcurves.assign(rig, action)
        out = []
        for f in frames:
            scene.frame_set(int(f))
            out.append(fn(rig.evaluated_get(bpy.context.evaluated_depsgraph_get())))
        return out
    finally:
        if swap:
            if not had:
                rig.animation_data_clear()
            else:
                rig.animation_data.action = prev
                if prev_slot is not None and rig.animation_data.action_slot != prev_slot:
                    rig.animation_data.action_slot = prev_slot
        scene.frame_set(current[0], subframe=current[1])


RELEASE_MARKER = "release"  # a timeline marker of this name (any case) sets the release frame


def marked_release(scene):
    """The frame of the scene's timeline marker "release" (any case), or 0 when there is none."""
    frames = [m.frame for m in scene.timeline_markers if m.name.strip().lower() == RELEASE_MARKER]
    return int(frames[0]) if frames else 0


def clip_frames(scene, source, inp):
    """(first, last) whole scene frames of the clip: the scene range, within the source Action's
    keys (no held pose before or after) and the simulated frames."""
    lo, hi = float(scene.frame_start), float(min(scene.frame_end, inp.sim_frames[-1]))
    if source is not None:
        r = source.frame_range
        lo, hi = max(lo, float(r[0])), min(hi, float(r[1]))
    return int(np.ceil(lo)), int(np.floor(hi))


def release_frame(scene, rig, source, hand_bone, given, inp, per_sample):
    """The release scene frame (whole): ``given`` (> 0), else the recorded release: the peak of
    the source Action's hand speed (its evaluated hand bone's world tail, central differences)
    inside the clip (:func:`clip_frames`). It must leave a frame either side in the clip."""
    lo, hi = clip_frames(scene, source, inp)
    lo = max(lo, int(np.ceil(scene.frame_start + per_sample)))  # sample 0 is the start pose
    if given > 0:
        if not lo + 1 <= given <= hi - 1:
            raise SynergistError(f"{THROW_OP}: release frame {given} is outside the clip's frames {lo + 1}-{hi - 1}")
        return int(given)
    if source is None:
        raise SynergistError(f"{THROW_OP}: {rig.name} has no target Action to find the recorded release in; "
                             "set the release frame")
    if hi - lo < 3:
        raise SynergistError(f"{THROW_OP}: the clip {lo}-{hi} of {source.name} is too short for a release")
    frames = np.arange(lo, hi + 1)
    tails = np.array(sample_rig(scene, rig, source, frames,
                                lambda ev: np.array(ev.matrix_world @ ev.pose.bones[hand_bone].tail, dtype=float)))
    speed = np.linalg.norm(tails[2:] - tails[:-2], axis=1)
    return int(frames[1 + int(np.argmax(speed))])


def goals_of(inp, shift=(0.0, 0.0, 0.0), aim=None):
    """The ``sim.direct.Goals`` of :func:`gather`'s inputs; a target (``aim``, default the goal's)
    in the model's world (scene = model + ``shift``, m)."""
    from ...sim import direct

    g = inp.goal
    if g["kind"] == "TARGET":
        aim = g["value"] if aim is None else aim
        return direct.Goals(target_m=tuple(float(x) for x in np.asarray(aim, dtype=float) - shift),
                            release_frame=inp.release_sample)
    if g["kind"] == "SPEED":
        return direct.Goals(release_speed_m_s=float(g["value"]), release_frame=inp.release_sample)
    return direct.Goals(release_speed_factor=1.0 + float(g["value"]) / 100.0, release_frame=inp.release_sample)


def compute(inp, progress=None):
    """Direct the throw (bpy-free), then check it: returns a :data:`ThrowResult` whose landing is
    within the tolerance of the target, or raises SynergistError with the miss distance (m), so
    nothing is written. Raises errors.Cancelled when ``progress`` is cancelled.

    With the rig's hand (the thesis arm's ``RigHand``) the goals are measured on the rig's hand in
    the scene, at the release frame, posed by the arm's hinge angles; the check re-simulates the
    new curves over the clip (what apply bakes) and takes the hand at release and its velocity by
    central differences of the frames either side, as the baked rig shows them. A target off the
    character's throwing direction turns its heading about the vertical through the shoulder
    (at most :data:`MAX_TURN_DEG`); the solve is re-aimed at that exact landing up to
    :data:`OUTER_ROUNDS` times. Without the rig's hand (MyoArm) the model's hand, shifted into the
    scene, is checked."""
    import time

    from . import simulate as simulate_scene
    from ...sim import ballistics, direct

    t0 = time.perf_counter()
    progress = as_progress(progress)
    progress(0.0, "directing the throw")
    settings_ = direct.DirectSettings(max_iter=inp.max_iter, threads=inp.threads)
    hand, target = inp.hand, inp.target_m
    land_z = float(target[2]) if target is not None else 0.0
    turn, aim, best = 0.0, target, None
    for rounds in range(1, (OUTER_ROUNDS if target is not None else 1) + 1):
        if hand is not None:
            hand.turn = turn_matrix(hand.shoulder_unturned(), turn)
        arm, W, shift = room(inp.kind).throw_arm(inp.sim, inp.W, inp.threads, hand)
        if rounds == 1 and target is not None and hand is not None:
            turn = _heading_turn(inp, arm, W, hand, target)
            if abs(np.degrees(turn)) > MAX_TURN_DEG:
                raise SynergistError(f"{THROW_OP}: {inp.target_object or 'the target'} is {np.degrees(turn):+.1f} "
                                     f"deg off the character's throwing direction (at most {MAX_TURN_DEG:g} deg "
                                     "turned); turn the character toward it")
            hand.turn = turn_matrix(hand.shoulder_unturned(), turn)
            arm, W, shift = room(inp.kind).throw_arm(inp.sim, inp.W, inp.threads, hand)
        progress.check()
        res = direct.direct(arm, W, inp.sim.C, goals_of(inp, shift, aim), settings_,
                            progress=lambda f, m: progress((rounds - 1 + f) / (rounds + 1), m),
                            cancel=progress.cancelled)
        res = in_scene(res, shift)
        out = simulate_scene.compute(inp.sim._replace(C=res.C))
        if hand is not None:
            k = int(inp.release_frame - inp.sim.frames[0])
            p, v = hand.exact(np.asarray(out.q, dtype=float)[k - 1:k + 2])
        else:
            p = np.asarray(res.achieved["release_position_m"], dtype=float)
            v = np.asarray(res.achieved["release_velocity_m_s"], dtype=float)
        land = ballistics.landing_point(p, v, land_z)
        miss = None if target is None else float(np.linalg.norm(land - target)) if np.all(np.isfinite(land)) \
            else float("inf")
        cand = ThrowResult(res, out, turn, hand.shoulder() if hand is not None else None, p, v, land, miss,
                           rounds, 0.0)
        if best is None or (miss is not None and miss < best.miss_m):
            best = cand
        if target is None or miss <= 0.5 * inp.tolerance_m or hand is None or not np.isfinite(miss):
            break
        # re-aim: the landing's bearing from the shoulder turns the heading, its range moves the aim
        s = hand.shoulder()
        turn += _bearing(land - s, target - s)
        if abs(np.degrees(turn)) > MAX_TURN_DEG:
            break
        aim = aim + (target - land) * np.array([1.0, 1.0, 0.0])
    progress.check()
    best = best._replace(seconds=time.perf_counter() - t0)
    check(inp, best)
    progress(1.0, "done")
    return best


def check(inp, res):
    """Raise SynergistError (one line, the miss in m) unless the landing of ``res`` (a
    :data:`ThrowResult`) is within the inputs' tolerance of the target and every number is finite."""
    name = inp.target_object or "the target"
    if not np.all(np.isfinite(res.release_m)) or not np.all(np.isfinite(res.velocity_m_s)):
        raise SynergistError(f"{THROW_OP}: the simulated hand at release frame {inp.release_frame} is not finite")
    if inp.target_m is None:
        if not np.all(np.isfinite(res.landing_m)):
            raise SynergistError(f"{THROW_OP}: the ball released at height {res.release_m[2]:.3f} m never comes "
                                 "down through z = 0.000 m")
        return
    if not np.isfinite(res.miss_m):
        raise SynergistError(f"{THROW_OP}: the ball released at height {res.release_m[2]:.3f} m never comes down "
                             f"through z = {inp.target_m[2]:.3f} m ({name}'s height); nothing changed")
    if res.miss_m > inp.tolerance_m:
        raise SynergistError(f"{THROW_OP}: the ball lands {res.miss_m:.2f} m from {name} (tolerance "
                             f"{inp.tolerance_m:g} m, release at frame {inp.release_frame}, "
                             f"{float(np.linalg.norm(res.velocity_m_s)):.1f} m/s); nothing changed")


def turn_matrix(pivot, angle):
    """4 x 4 world turn by ``angle`` rad about the vertical through ``pivot`` (3,) m."""
    c, s_ = np.cos(angle), np.sin(angle)
    R = np.eye(4)
    R[:2, :2] = [[c, -s_], [s_, c]]
    T = np.eye(4)
    T[:3, 3] = pivot
    Ti = np.eye(4)
    Ti[:3, 3] = -np.asarray(pivot, dtype=float)
    return T @ R @ Ti


def _bearing(frm, to):
    """Signed horizontal angle (rad) from the vector ``frm`` to ``to`` (about +z)."""
    d = np.arctan2(to[1], to[0]) - np.arctan2(frm[1], frm[0])
    return float((d + np.pi) % (2 * np.pi) - np.pi)


def _heading_turn(inp, arm, W, hand, target):
    """The turn (rad) that puts the original throw's landing (or, when it never comes down through
    the target's height, its release velocity) on the target's bearing from the shoulder."""
    from ...sim import ballistics, direct

    orig = direct.original_release(arm, W, inp.sim.C, release_frame=inp.release_sample, land_z_m=float(target[2]))
    p, v = np.asarray(orig["release_position_m"]), np.asarray(orig["release_velocity_m_s"])
    land = ballistics.landing_point(p, v, float(target[2]))
    s = hand.shoulder()
    ahead = land - s if np.all(np.isfinite(land)) else v
    if np.hypot(ahead[0], ahead[1]) < 1e-9:
        return 0.0
    return _bearing(ahead, target - s)


def in_scene(res, shift):
    """``res`` with its points (release position, landing; goal, original and achieved) moved from
    the model's world into the scene's: scene = model + ``shift`` (3,) m."""
    shift = np.asarray(shift, dtype=float)
    for d in (res.goal, res.original, res.achieved):
        for key in ("release_position_m", "landing_m"):
            if key in d:
                d[key] = [float(x) for x in np.asarray(d[key], dtype=float) + shift]
    return res


def flight_frames(p0_m, v0_m_s, land_z_m, f_rel, fps, frame_end):
    """The ball's drag-free flight (g = 9.81 m/s^2) from ``p0_m`` with ``v0_m_s``, released at scene
    frame ``f_rel``, sampled at every whole scene frame after it down to ``land_z_m`` and no later
    than ``frame_end`` (the last key then at the scene's end). Returns (frames (n,), positions
    (n x 3) m, landing (3,) m, landing frame, flight time s)."""
    from ...sim import ballistics

    t_land = ballistics.landing_time(p0_m, v0_m_s, land_z_m)
    if not np.isfinite(t_land):
        raise SynergistError(f"{THROW_OP}: the ball released at height {p0_m[2]:.3f} m never comes down "
                             f"through z = {land_z_m:.3f} m")
    f_land = f_rel + t_land * fps
    frames = np.arange(np.floor(f_rel) + 1, min(np.ceil(f_land) - 1, frame_end) + 1)
    frames = np.append(frames, min(f_land, float(frame_end)))
    frames = frames[frames > f_rel]
    path = ballistics.positions(p0_m, v0_m_s, (frames - f_rel) / fps)
    landing = ballistics.positions(p0_m, v0_m_s, [t_land])[0]
    landing[2] = land_z_m
    return frames, path, landing, float(f_land), float(t_land)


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


def bake_ball(scene, rig, inp, f_rel, frames, path):
    """Bake the ball: held by the hand bone up to the release scene frame ``f_rel`` (Child Of
    "Hold", influence 1), then free at the world ``path`` (n x 3) m keyed at scene ``frames`` (n,)
    (:func:`flight_frames`: inside the scene range; influence 0). Returns (ball object, its new
    Action)."""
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
    held = np.array([float(scene.frame_start), f_rel])
    free = np.asarray(frames, dtype=float)
    length = float(rig.pose.bones[inp.hand_bone].length)
    # the hand bone's tail in the bone's space while held, then the world path
    loc = np.vstack([np.tile([0.0, length, 0.0], (2, 1)), np.asarray(path, dtype=float)])
    keys = np.concatenate([held, free])
    interp = ["CONSTANT", "CONSTANT"] + ["LINEAR"] * free.size
    for k in range(3):
        fc = fcurves.ensure(action, "location", k, group="Ball", id_data=ball)
        fcurves.write_keys(fc, keys, loc[:, k], interpolation=interp, handles="VECTOR")
    fc = fcurves.ensure(action, f'constraints["{HOLD}"].influence', 0, group="Ball", id_data=ball)
    fcurves.write_keys(fc, [held[0], held[-1], free[0]], [1.0, 1.0, 0.0], interpolation="CONSTANT")
    fcurves.assign(ball, action)
    return ball, action


def _channel(rig, action, bone, path, k, frames):
    """Values (T x k) of the pose bone channel ``path`` at ``frames`` from ``action`` (the pose
    bone's current value where a component has no curve)."""
    from ..bridge import fcurves

    current = tuple(getattr(rig.pose.bones[bone], path))
    out = np.empty((len(frames), k))
    for i in range(k):
        fc = fcurves.find(action, f'pose.bones["{bone}"].{path}', index=i, id_data=rig)
        out[:, i] = fcurves.evaluate(fc, frames) if fc is not None else current[i]
    return out


def turn_rig(rig, action, frames, turn):
    """Turn the motion of ``action`` by the world ``turn`` (4 x 4, a rotation about a vertical):
    every root bone's location and rotation keyed at scene ``frames`` (LINEAR) so that the whole
    rig's world pose is ``turn`` @ its pose (the rig object's own transform is not touched)."""
    import mathutils

    from . import armature
    from ..bridge import fcurves

    mw = np.array(rig.matrix_world, dtype=float)
    X_arm = np.linalg.inv(mw) @ np.asarray(turn, dtype=float) @ mw
    frames = np.asarray(frames, dtype=float)
    for pb in rig.pose.bones:
        if pb.parent is not None:
            continue
        L = np.array(pb.bone.matrix_local, dtype=float)
        X = mathutils.Matrix((np.linalg.inv(L) @ X_arm @ L).tolist())
        rpath, k = armature.rotation_channels(pb.rotation_mode)
        quats = armature.values_to_quats(_channel(rig, action, pb.name, rpath, k, frames), pb.rotation_mode)
        locs = _channel(rig, action, pb.name, "location", 3, frames)
        scales = _channel(rig, action, pb.name, "scale", 3, frames)
        new_loc, new_rot = [], []
        for loc, q, sc in zip(locs, quats, scales):
            basis = mathutils.Matrix.LocRotScale(mathutils.Vector(loc), mathutils.Quaternion(q), mathutils.Vector(sc))
            t, r, _ = (X @ basis).decompose()
            new_loc.append(tuple(t))
            new_rot.append(tuple(r))
        values = armature.quats_to_values(np.array(new_rot), pb.rotation_mode)
        for path, vals in (("location", np.array(new_loc)), (rpath, values)):
            for i in range(vals.shape[1]):
                fc = fcurves.ensure(action, f'pose.bones["{pb.name}"].{path}', index=i, group=pb.name, id_data=rig)
                fcurves.write_keys(fc, frames, vals[:, i], interpolation="LINEAR", handles="VECTOR")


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
    """Write the checked result (main thread): backup, new c_i keys, the bake of the simulation
    :func:`compute` checked (and the heading turn), the ball and the landing Empty, the report.
    Returns the report dict.

    With the rig's hand (thesis arm) the ball leaves along the checked flight: from the rig's hand
    at release with its velocity by central differences of the baked frames; ``hand_offset_m``
    is the evaluated baked hand's distance from it (0 up to rounding). Without it (MyoArm) the
    ball leaves the rig's evaluated hand with the model's release velocity and ``hand_offset_m``
    is the rig's hand off the model's."""
    import bpy

    from . import backups, simulate as simulate_scene
    from ...sim import direct

    obj = bpy.data.objects[inp.sim.controls_name]
    rig = bpy.data.objects[inp.sim.rig_name]
    action = bpy.data.actions[inp.action_name]
    d = res.direct
    backup = backups.stash(action, THROW_OP, obj.id_type)
    write_curves(obj, action, inp, d)  # user edits from now on (not mark_written), as Optimise
    sim_action = simulate_scene.apply(scene, inp.sim._replace(C=d.C), res.sim_out)
    if res.pivot_m is not None and abs(res.turn_rad) > 1e-9:
        turn_rig(rig, sim_action, inp.sim.frames, turn_matrix(res.pivot_m, res.turn_rad))
    f_rel = float(inp.release_frame)
    hand = evaluated_world(scene, f_rel, rig, inp.hand_bone)
    land_z = float(inp.target_m[2]) if inp.target_m is not None else 0.0
    p0 = np.asarray(res.release_m, dtype=float) if inp.hand is not None else hand
    fps = scene.render.fps / scene.render.fps_base
    frames, path, landing, f_land, t_fly = flight_frames(p0, np.asarray(res.velocity_m_s, dtype=float), land_z,
                                                         f_rel, fps, scene.frame_end)
    ball, ball_action = bake_ball(scene, rig, inp, f_rel, frames, path)
    landing_obj = _landing_empty(scene, rig, landing)
    achieved = direct.release_summary(p0, np.asarray(res.velocity_m_s, dtype=float), land_z)
    report = d.report()
    report.update(
        achieved=achieved, errors=direct.goal_errors(d.goal, achieved), model_achieved=d.achieved,
        goal_input=inp.goal, landing_m=[float(x) for x in landing], flight_time_s=t_fly,
        release_scene_frame=f_rel, landing_scene_frame=f_land, backup=backup.name, ball=ball.name,
        ball_action=ball_action.name, landing_object=landing_obj.name, sim_action=sim_action.name,
        hand_offset_m=float(np.linalg.norm(hand - np.asarray(res.release_m, dtype=float))),
        turn_deg=float(np.degrees(res.turn_rad)), rounds=int(res.rounds), seconds=round(float(res.seconds), 4),
        tolerance_m=float(inp.tolerance_m), r2_sim={k: float(v) for k, v in (res.sim_out.r2 or {}).items()},
        scene_frame_end=int(scene.frame_end), ball_last_frame=float(frames[-1]))
    if inp.target_m is not None:
        report["landing_scene_error_m"] = float(np.linalg.norm(landing - np.asarray(inp.target_m)))
    settings(scene).sim.throw_report = json.dumps(report)
    return report


def throw_scene(scene, progress=None):
    """Gather, compute and apply synchronously (headless). Returns the report dict."""
    inp = gather(scene)
    return apply(scene, inp, compute(inp, progress))


def report_lines(report):
    """The panel's lines for a report dict (goal, achieved, errors, landing); every number finite."""
    if not report:
        return []
    g, a, e = report.get("goal", {}), report.get("achieved", {}), report.get("errors", {})
    lines = []
    if "release_speed_m_s" in g:
        lines.append(f"speed goal {g['release_speed_m_s']:.3f} m/s, achieved {a['release_speed_m_s']:.3f} "
                     f"({100 * e.get('release_speed_relative', 0.0):+.2f} %)")
    else:
        lines.append(f"speed {a.get('release_speed_m_s', 0.0):.3f} m/s "
                     f"(was {report.get('original', {}).get('release_speed_m_s', 0.0):.3f})")
    lines.append(f"release height {a.get('release_height_m', 0.0):.3f} m at frame "
                 f"{report.get('release_scene_frame', 0):g}")
    if "landing_m" in g:
        lines.append("target {:.2f} {:.2f} {:.2f} m, lands {:.3f} m off (tolerance {:g} m)".format(
            *g["landing_m"], report.get("landing_scene_error_m", 0.0), report.get("tolerance_m", 0.0)))
    land = report.get("landing_m")
    if land:
        lines.append("landing {:.3f} {:.3f} {:.3f} m".format(*land))
    if abs(report.get("turn_deg", 0.0)) > 0.05:
        lines.append(f"heading turned {report['turn_deg']:+.1f} deg to face the target")
    if report.get("hand_offset_m", 0.0) > 0.005:
        lines.append(f"rig hand {report['hand_offset_m']:.3f} m off the model's hand at release")
    if report.get("landing_scene_frame", 0) > report.get("scene_frame_end", float("inf")):
        lines.append(f"lands at frame {report['landing_scene_frame']:.0f}, after the scene's end "
                     f"(the ball is keyed to frame {report.get('scene_frame_end', 0)})")
    lines.append(f"{report.get('message', '')}, {report.get('seconds', 0.0):.1f} s")
    return lines
