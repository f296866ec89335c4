"""Import motion capture into the scene: BVH / FBX through Blender's own importers, C3D
markers as animated empties, and *Drive Arm*, the arm bones driven from those markers (its one
room: gather -> compute -> apply).

The stage an import sets (:func:`choose_rate`, :func:`set_clip_range`, :func:`unit_scale`), each
said in one line of the import's notes (the operator's report):

- Frame rate: ``rate_mode`` "ADAPT" sets the scene rate to the recording's (one key per sample,
  non-integer rates through ``fps_base``); "RESAMPLE" keeps the scene rate and resamples the
  data onto the scene's frames (linear interpolation; BVH through the importer's time scaling,
  FBX by retiming its keys); "AUTO" (the default) resamples when the scene already plays another
  Action (its rate stays; "kept 60 fps; markers resampled from 360 Hz ...") and adapts on an
  empty scene. Sample k (time k / rate s) lands on frame ``frame_start + t * fps``.
- Frame range: the scene's range becomes the imported clip's (several files: their span).
- Unit (BVH / FBX): ``scale`` "AUTO" reads it from the skeleton's size (BVH: the extent of the
  hierarchy's OFFSETs, before import, applied as the importer's ``global_scale``; FBX: the
  world-space upper arm, object scale included, else the extent, applied as a scale of the
  new top-level objects): the candidate 1, 0.01 or 0.001 bringing it closest to a typical size.
- Rate and range are set only once the importer succeeded: a failed import leaves them as they were.

Drive Arm (:func:`drive_gather` -> :func:`drive_compute` in a worker -> :func:`drive_apply`;
:func:`drive_arm_from_markers` runs the three; the operators read the markers of
:func:`marker_collection` and bake onto :func:`drive_target`, the picked or active armature,
a stick arm only when asked for): the ISB joint angles of the trial
(``analysis.angles.from_c3d``, as the ``angles`` verb) resampled onto the marker empties' frames
and posed on the rig relative to its chest bone and its own rest pose (addon/scene/arm_pose.py),
baked into "<trial> arm". A left arm's angles (mirrored to read as a right arm's by
``analysis.angles``) drive the rig's left arm, posed as the mirror image of a right arm
(``rig_pose.mirrored``); a rig without a left arm gets them on its right arm, and the Action's
notes say so. Marker sets without thorax markers (the planar demo's four markers) fall back on
:func:`drive_arm_from_centres`: joint centres are the means of the marker groups found by
:func:`joint_markers` (shoulder: acromion; elbow: the epicondyles; wrist: the styloids; hand:
index/metacarpal), added as animated empties; the arm bones get constraints towards them (upper
arm COPY_LOCATION to the shoulder, and each bone a DAMPED_TRACK of its Y axis to the next
centre), then an evaluate-and-key loop bakes the constrained pose to rotation keys
(``fcurves.write_keys``) and the constraints are removed (lab-fixed: no thorax; the Action says
so in ``synergist_notes``).
"""

import os
import re
from collections import namedtuple

import bpy
import mathutils
import numpy as np

from . import arm_pose, armature, rig as demo_rig
from ..bridge import fcurves
from ...errors import SynergistError
from ..props import settings
from ...sim import rig_pose as RP

MARKER_SIZE_M = 0.02
_UNIT_M = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


def scene_fps(scene):
    return scene.render.fps / scene.render.fps_base


def set_scene_rate(scene, rate_hz):
    """Scene frame rate = rate_hz (integer fps with fps_base for non-integer rates)."""
    if not rate_hz > 0:
        raise SynergistError(f"frame rate {rate_hz!r} Hz: must be positive")
    fps = max(1, int(round(rate_hz)))
    scene.render.fps = fps
    scene.render.fps_base = fps / float(rate_hz)


def _new_objects(before):
    return [o for o in bpy.data.objects if o not in before]


# ---------------------------------------------------------------- the stage an import sets

def scene_has_animation(scene, exclude=()):
    """True when an object of ``scene`` (other than those in ``exclude``) plays an Action."""
    return any(fcurves.active_action(o) is not None for o in scene.objects if o not in exclude)


def choose_rate(scene, rate_hz, rate_mode, what, exclude=()):
    """("ADAPT" or "RESAMPLE", one-line note or "") for a clip of ``what`` ("markers", "BVH",
    "FBX") sampled at ``rate_hz`` (Hz): the explicit ``rate_mode``, or with "AUTO" the rule
    that a scene already playing another Action keeps its rate (the clip is resampled onto
    its frames) and an empty scene adapts. The scene is not changed here."""
    if rate_mode not in ("AUTO", "ADAPT", "RESAMPLE"):
        raise SynergistError(f"frame rate mode {rate_mode!r}: expected AUTO, ADAPT or RESAMPLE")
    fps = scene_fps(scene)
    if not rate_hz > 0 or abs(rate_hz - fps) < 1e-6:
        return "ADAPT", ""
    mode = rate_mode
    if rate_mode == "AUTO":
        mode = "RESAMPLE" if scene_has_animation(scene, exclude) else "ADAPT"
    if mode == "ADAPT":
        return mode, f"scene rate {fps:g} -> {rate_hz:g} fps (the {what} rate)"
    hint = " (choose Adapt scene rate to key every sample)" if rate_mode == "AUTO" else ""
    return mode, f"kept {fps:g} fps; {what} resampled from {rate_hz:g} Hz{hint}"


def set_clip_range(scene, first, last):
    """Scene frame range = the clip's frames ``first``..``last``; returns the one-line note."""
    first, last = int(np.floor(first + 1e-6)), int(np.ceil(last - 1e-6))
    scene.frame_start, scene.frame_end = first, max(first + 1, last)
    return f"Scene range set to {scene.frame_start}-{scene.frame_end} (the clip)"


def action_range(rig):
    """(first, last) keyed frame of ``rig``'s active Action, or None."""
    action = fcurves.active_action(rig)
    if action is None:
        return None
    keys = [kp.co[0] for fc in fcurves.all_fcurves(action, rig) for kp in fc.keyframe_points]
    return (min(keys), max(keys)) if keys else None


SCALES = {"AUTO": None, "1": 1.0, "0.01": 0.01, "0.001": 0.001}
UNIT_NAMES = {1.0: "metres", 0.01: "centimetres", 0.001: "millimetres"}
UPPER_ARM_M = 0.3   # a typical upper arm, m (0.2-0.45 m reads as metres)
SKELETON_M = 1.0    # between an arm-only rig (about 0.65 m) and a whole body (about 1.7 m)


def unit_scale(length, typical_m):
    """The scale (1, 0.01 or 0.001) that brings a ``length`` in the file's units closest (in
    ratio) to ``typical_m`` metres: an upper arm of 31.7 units is centimetres (0.01)."""
    if not length > 0:
        return 1.0
    return min(UNIT_NAMES, key=lambda s: abs(np.log10(length * s / typical_m)))


def bvh_header(filepath):
    """(skeleton extent in the file's units, frames, frame time s or None) of a BVH file: the
    joints' rest positions from the OFFSETs of the hierarchy (End Sites included); the extent
    is the largest of their x, y, z ranges (a standing body's height or arm span)."""
    stack, points, frames, frame_time = [np.zeros(3)], [], None, None
    with open(filepath, encoding="utf-8", errors="replace") as f:
        for line in f:
            tok = line.split()
            if not tok:
                continue
            head = tok[0].upper()
            try:
                if head == "OFFSET" and len(tok) >= 4:
                    stack[-1] = stack[-1] + np.array([float(v) for v in tok[1:4]])
                    points.append(stack[-1])
                elif "{" in tok or "}" in tok:  # also "JOINT name {" on one line
                    for t in tok:
                        if t == "{":
                            stack.append(stack[-1].copy())
                        elif t == "}" and len(stack) > 1:
                            stack.pop()
                elif head == "FRAMES:" and len(tok) > 1:
                    frames = int(float(tok[1]))
                elif head == "FRAME" and len(tok) > 2 and tok[1].upper() == "TIME:":
                    frame_time = float(tok[2])
                    break
            except ValueError:
                raise SynergistError(f"{filepath}: bad line {line.strip()[:60]!r}") from None
    if not points:
        raise SynergistError(f"{filepath}: no HIERARCHY OFFSETs (not a BVH file?)")
    P = np.array(points)
    return float(np.max(P.max(axis=0) - P.min(axis=0))), frames, frame_time


def world_upper_arm_m(rig):
    """World-space length (m, object scale included) of ``rig``'s right upper arm, or None."""
    try:
        _, names = armature.detect_arm_bones(rig)
    except SynergistError:
        return None
    b = rig.data.bones[names[0]]
    return float((rig.matrix_world @ b.tail_local - rig.matrix_world @ b.head_local).length)


def world_extent(rig):
    """The largest x, y, z range (scene units) of ``rig``'s rest bone heads and tails in world space."""
    mw = rig.matrix_world
    P = np.array([tuple(mw @ v) for b in rig.data.bones for v in (b.head_local, b.tail_local)])
    return float(np.max(P.max(axis=0) - P.min(axis=0))) if P.size else 0.0


def _scale_note(what, scale, measured, chosen):
    unit = UNIT_NAMES.get(scale, f"x {scale:g}")
    how = f"detected from the {measured}" if chosen == "AUTO" else "as chosen"
    return f"{what} in {unit} ({how}) -> import scale {scale:g}"


def import_bvh(context, filepath, rate_mode="AUTO", frame_start=1, axis_forward="-Z", axis_up="Y",
               scale="AUTO", notes=None):
    """Import a BVH file with Blender's BVH importer; returns the new armature object.

    ``axis_forward``/``axis_up``: the file's axes (BVH is usually Y up; Blender's own exporter
    writes Blender's Z-up space, so its files need axis_forward="Y", axis_up="Z").
    ``scale``: "AUTO" (the unit read from the skeleton's extent, :func:`unit_scale`), or "1",
    "0.01", "0.001" (the importer's ``global_scale``: bones and root motion in metres).
    ``rate_mode``: :func:`choose_rate`. Only after the importer succeeded are the scene rate
    and range set (the range to the clip's keyed frames); ``notes`` (a list) gets one line each.
    """
    if not os.path.isfile(filepath):
        raise SynergistError(f"{filepath}: no such BVH file")
    if str(scale) not in SCALES:
        raise SynergistError(f"import scale {scale!r}: expected one of {', '.join(SCALES)}")
    notes = [] if notes is None else notes
    extent, _, frame_time = bvh_header(filepath)
    s = SCALES[str(scale)]
    s = unit_scale(extent, SKELETON_M) if s is None else s
    scene = context.scene
    rate = 1.0 / frame_time if frame_time and frame_time > 0 else scene_fps(scene)
    rate = float(round(rate)) if abs(rate - round(rate)) < 1e-4 * rate else rate  # "Frame Time: 0.0166667"
    mode, rate_note = choose_rate(scene, rate, rate_mode, "BVH")
    before = set(bpy.data.objects)
    try:
        bpy.ops.import_anim.bvh(filepath=filepath, frame_start=frame_start, global_scale=s,
                                update_scene_fps=False, use_fps_scale=(mode == "RESAMPLE"),
                                update_scene_duration=False, axis_forward=axis_forward, axis_up=axis_up)
    except RuntimeError as exc:
        raise SynergistError(f"{filepath}: the BVH importer failed ({' '.join(str(exc).split())})") from None
    rigs = [o for o in _new_objects(before) if o.type == "ARMATURE"]
    if not rigs:
        raise SynergistError(f"{filepath}: the BVH importer made no armature")
    if mode == "ADAPT" and rate_note:
        set_scene_rate(scene, rate)
    notes += [n for n in (rate_note,) if n]
    arm = world_upper_arm_m(rigs[0])
    note = _scale_note("BVH", s, f"skeleton's extent {extent:.4g} units", str(scale))
    notes.append(note + (f" (upper arm {arm:.3f} m)" if arm else ""))
    span = action_range(rigs[0])
    if span:
        notes.append(set_clip_range(scene, *span))
    return rigs[0]


def _retime(rig, k, frame_start):
    """Scale the key times of ``rig``'s Action by ``k`` about ``frame_start`` (a rate change)."""
    action = fcurves.active_action(rig)
    for fc in fcurves.all_fcurves(action, rig) if action is not None else ():
        for kp in fc.keyframe_points:
            for co in (kp.co, kp.handle_left, kp.handle_right):
                co[0] = frame_start + (co[0] - frame_start) * k
        fc.update()


def import_fbx(context, filepath, rate_mode="AUTO", scale="AUTO", notes=None):
    """Import an FBX file with Blender's FBX importer; returns the new armature objects.

    ``scale``: "AUTO": the unit read from the world-space skeleton (the right upper arm if the
    rig has one, else its extent; object scales such as Mixamo's 0.01 included), or "1",
    "0.01", "0.001"; applied as a scale of the new top-level objects about the origin.
    The importer sets the file's frame rate: with "RESAMPLE" (or "AUTO" on a scene playing
    another Action) the scene's rate is put back and the keys retimed onto it. On failure the
    scene rate and range are as before; ``notes`` (a list) gets one line each.
    """
    if not os.path.isfile(filepath):
        raise SynergistError(f"{filepath}: no such FBX file")
    if str(scale) not in SCALES:
        raise SynergistError(f"import scale {scale!r}: expected one of {', '.join(SCALES)}")
    notes = [] if notes is None else notes
    scene = context.scene
    before = set(bpy.data.objects)
    old = (scene.render.fps, scene.render.fps_base, scene.frame_start, scene.frame_end)
    old_fps = scene_fps(scene)
    try:
        bpy.ops.import_scene.fbx(filepath=filepath, use_anim=True)
        rigs = [o for o in _new_objects(before) if o.type == "ARMATURE"]
        if not rigs:
            raise SynergistError(f"{filepath}: the FBX file has no armature")
    except (RuntimeError, SynergistError) as exc:
        scene.render.fps, scene.render.fps_base, scene.frame_start, scene.frame_end = old
        if isinstance(exc, SynergistError):
            raise
        raise SynergistError(f"{filepath}: the FBX importer failed ({' '.join(str(exc).split())})") from None
    new = _new_objects(before)
    rate = scene_fps(scene)
    scene.render.fps, scene.render.fps_base = old[:2]
    mode, rate_note = choose_rate(scene, rate, rate_mode, "FBX", exclude=new)
    if mode == "ADAPT":
        set_scene_rate(scene, rate)
    else:
        for rig in rigs:
            _retime(rig, old_fps / rate, (action_range(rig) or (1.0,))[0])
    notes += [n for n in (rate_note,) if n]
    arm = world_upper_arm_m(rigs[0])
    measured = (f"upper arm {arm:.4g} units" if arm else f"skeleton's extent {world_extent(rigs[0]):.4g} units")
    s = SCALES[str(scale)]
    if s is None:
        s = unit_scale(arm, UPPER_ARM_M) if arm else unit_scale(world_extent(rigs[0]), SKELETON_M)
    if s != 1.0:
        S = mathutils.Matrix.Scale(s, 4)
        for ob in new:
            if ob.parent is None:
                ob.matrix_world = S @ ob.matrix_world
        context.view_layer.update()
    arm = world_upper_arm_m(rigs[0])
    notes.append(_scale_note("FBX", s, measured, str(scale)) + (f" (upper arm {arm:.3f} m)" if arm else ""))
    spans = [r for r in (action_range(rig) for rig in rigs) if r]
    if spans:
        notes.append(set_clip_range(scene, min(a for a, _ in spans), max(b for _, b in spans)))
    return rigs


def read_markers(filepath):
    """(labels, positions T x M x 3 in m with NaN for gaps, rate Hz) of a C3D file's markers."""
    from ...analysis import recordings

    rec = recordings.load_c3d(filepath)
    unit = (rec.point_units or "mm").strip().lower()
    if unit not in _UNIT_M:
        raise SynergistError(f"{filepath}: unknown marker unit {rec.point_units!r} (expected mm, cm or m)")
    return list(rec.point_labels), np.asarray(rec.points, dtype=float) * _UNIT_M[unit], float(rec.point_rate)


def _fill(p):
    """Fill NaN frames of a T x 3 track linearly (constant at the ends); None if < 2 valid."""
    ok = np.all(np.isfinite(p), axis=1)
    if ok.sum() < 2:
        return None
    if ok.all():
        return p
    t = np.arange(p.shape[0])
    out = p.copy()
    for j in range(3):
        out[~ok, j] = np.interp(t[~ok], t[ok], p[ok, j])
    return out


def resample(positions, rate_hz, fps, frame_start=1.0):
    """(frames, positions) of a T x ... track at rate_hz on the scene's integer frames."""
    T = positions.shape[0]
    if abs(rate_hz - fps) < 1e-9:
        return frame_start + np.arange(T, dtype=float), positions
    t_end = (T - 1) / rate_hz
    frames = frame_start + np.arange(int(np.floor(t_end * fps + 1e-9)) + 1, dtype=float)
    t = (frames - frame_start) / fps
    t_in = np.arange(T) / rate_hz
    flat = positions.reshape(T, -1)
    out = np.empty((frames.size, flat.shape[1]))
    for j in range(flat.shape[1]):
        col = flat[:, j]
        ok = np.isfinite(col)
        out[:, j] = np.interp(t, t_in[ok], col[ok]) if ok.sum() >= 2 else np.nan
    return frames, out.reshape((frames.size,) + positions.shape[1:])


def key_empty(context, name, frames, track_m, collection, size=MARKER_SIZE_M):
    """An empty ``name`` in ``collection`` whose location is keyed to track_m (T x 3, m)."""
    obj = bpy.data.objects.new(name, None)
    obj.empty_display_type = "PLAIN_AXES"
    obj.empty_display_size = size
    collection.objects.link(obj)
    action = fcurves.new_action(f"{name} markers")
    fcurves.assign(obj, action)
    for axis in range(3):
        fc = fcurves.ensure(action, "location", index=axis, group="Location", id_data=obj)
        fcurves.write_keys(fc, frames, track_m[:, axis], interpolation="LINEAR")
    return obj


def import_c3d_markers(context, filepath, rate_mode="AUTO", trial=None, frame_start=1.0, data=None, notes=None):
    """Markers of a C3D file as animated empties in a new collection "<trial> markers".

    ``data``: the file's :func:`read_markers` result when already read (e.g. in a worker
    thread). Gaps (occluded frames) are filled linearly; a marker with fewer than two frames is
    skipped. ``rate_mode``: :func:`choose_rate` ("AUTO": a scene already playing another Action
    keeps its rate and the markers are resampled). The scene's rate and range (to the clip's
    frames) are set once the empties are built; ``notes`` (a list) gets one line each.
    Returns the collection (ID properties: synergist_file, rate_hz, markers).
    """
    if data is None and not os.path.isfile(filepath):
        raise SynergistError(f"{filepath}: no such C3D file")
    labels, pos, rate = data if data is not None else read_markers(filepath)
    if not labels:
        raise SynergistError(f"{filepath}: the C3D file has no markers")
    scene = context.scene
    notes = [] if notes is None else notes
    trial = trial or os.path.splitext(os.path.basename(filepath))[0]
    mode, rate_note = choose_rate(scene, rate, rate_mode, "markers")
    frames, pos = resample(pos, rate, rate if mode == "ADAPT" else scene_fps(scene), frame_start)
    tracks = [(label, _fill(pos[:, m, :])) for m, label in enumerate(labels)]
    tracks = [(label, t) for label, t in tracks if t is not None]
    if not tracks:
        raise SynergistError(f"{filepath}: no marker has two or more recorded frames")
    coll = bpy.data.collections.new(f"{trial} markers")
    scene.collection.children.link(coll)
    for label, track in tracks:
        key_empty(context, f"{trial}:{label}", frames, track, coll)
    coll["synergist_file"] = os.path.abspath(filepath)
    coll["rate_hz"] = float(rate)
    coll["markers"] = ",".join(label for label, _ in tracks)
    if mode == "ADAPT" and rate_note:
        set_scene_rate(scene, rate)
    notes += [n for n in (rate_note,) if n]
    notes.append(set_clip_range(scene, frames[0], frames[-1]))
    return coll


# Joint centres from marker labels; each entry: alternatives in priority order, each a list of
# label stems (namespace "Subject:" and case ignored) whose mean is the centre.
JOINT_MARKERS = {
    "shoulder": [["RSHO"], ["ACRO_tip"], ["ACRO"], ["RACR"], ["SHO"], ["SHOULDER"]],
    "elbow": [["RELB"], ["EPICl", "EPICm"], ["RLEL", "RMEL"], ["RELBL", "RELBM"], ["ELB"], ["ELBOW"]],
    "wrist": [["RWRI"], ["STYLr", "STYLu"], ["RWRA", "RWRB"], ["RRSP", "RUSP"], ["WRIST"], ["WRI"]],
    "hand": [["RHAND"], ["RCAR"], ["INDEX"], ["RFIN"], ["MEDH"], ["HAND"]],
}
JOINTS = ("shoulder", "elbow", "wrist", "hand")


def _stem(label):
    return label.strip().rsplit(":", 1)[-1].strip().lower()


def joint_markers(labels):
    """dict joint -> the labels whose mean is that joint centre (SynergistError if one is missing)."""
    by_stem = {}
    for label in labels:
        by_stem.setdefault(_stem(label), label)
    out = {}
    for joint in JOINTS:
        for group in JOINT_MARKERS[joint]:
            hit = [by_stem.get(g.lower()) for g in group]
            if all(hit):
                out[joint] = hit
                break
        else:
            raise SynergistError(f"markers: no {joint} marker found among {len(labels)} labels "
                                 f"(looked for {', '.join('+'.join(g) for g in JOINT_MARKERS[joint])})")
    return out


def joint_centres(labels, positions):
    """dict joint -> T x 3 track (m): the mean of the joint's markers (gaps filled)."""
    groups = joint_markers(labels)
    index = {label: k for k, label in enumerate(labels)}
    out = {}
    for joint, group in groups.items():
        tracks = [_fill(positions[:, index[g], :]) for g in group]
        if any(t is None for t in tracks):
            raise SynergistError(f"markers: {joint} marker {group} has fewer than two frames")
        out[joint] = np.mean(tracks, axis=0)
    return out


def _collection_tracks(coll):
    """(labels, T x M x 3 positions, frames) read back from a marker collection's empties."""
    labels, tracks, frames = [], [], None
    for obj in coll.objects:
        action = fcurves.active_action(obj)
        if action is None or ":" not in obj.name:
            continue
        cols = []
        for axis in range(3):
            fc = fcurves.find(action, "location", axis, id_data=obj)
            f, v = fcurves.read_keys(fc)
            cols.append(v)
        frames = f
        labels.append(obj.name.split(":", 1)[1])
        tracks.append(np.stack(cols, axis=1))
    return labels, np.stack(tracks, axis=1), frames


def _arm_bones(rig):
    _, names = armature.detect_arm_bones(rig)
    return names


def _exclude_others(context, keep):
    """Exclude the view layer's top-level collections not in ``keep``; returns those excluded."""
    out = []
    for lc in context.view_layer.layer_collection.children:
        if lc.collection not in keep and not lc.exclude:
            lc.exclude = True
            out.append(lc)
    return out


# ---------------------------------------------------------------- Drive Arm: gather -> compute -> apply

DriveInputs = namedtuple("DriveInputs", "path rig_name trial coll_name fps frame_start side")
DriveOutput = namedtuple("DriveOutput", "time_s angles side rate_hz notes")


def first_frame(coll, default):
    """The scene frame of the first marker sample of collection ``coll`` (``default`` without one)."""
    for obj in coll.objects if coll is not None else ():
        act = fcurves.active_action(obj)
        fc = fcurves.find(act, "location", 0, id_data=obj) if act is not None else None
        if fc is not None and len(fc.keyframe_points):
            return float(fc.keyframe_points[0].co[0])
    return float(default)


def drive_gather(context, coll=None, filepath=None, rig=None, side="auto"):
    """Plain inputs of Drive Arm: the C3D path (``filepath`` or the marker collection's
    ``synergist_file``), the rig (None: a demo arm is made in apply), the frame mapping."""
    scene = context.scene
    path = filepath or (coll.get("synergist_file") if coll is not None else None)
    if not path:
        raise SynergistError(f"{getattr(coll, 'name', 'markers')}: no C3D file recorded for these markers")
    if not os.path.isfile(path):
        raise SynergistError(f"{path}: no such C3D file")
    if rig is not None:
        armature.detect_arm(rig)  # a rig without a right arm fails here, before the worker runs
    trial = coll.name[:-len(" markers")] if coll is not None and coll.name.endswith(" markers") else \
        os.path.splitext(os.path.basename(path))[0]
    fps = scene.render.fps / scene.render.fps_base
    return DriveInputs(path, rig.name if rig is not None else "", trial, coll.name if coll is not None else "",
                       float(fps), first_frame(coll, scene.frame_start), side)


def drive_compute(inp, progress=None):
    """The ISB angles of the trial (bpy-free; the ``angles`` verb's computation)."""
    from ..jobs import as_progress
    from ...analysis import angles as A

    progress = as_progress(progress)
    progress(0.05, "reading markers and computing ISB angles")
    import warnings

    from ...analysis import recordings
    from ...analysis.angles import markersets

    rec = recordings.load_c3d(inp.path)
    try:
        markersets.resolve([str(x) for x in rec.point_labels], None, inp.path)
    except SynergistError as exc:  # no thorax/arm marker set: the joint-centre fallback in apply
        return DriveOutput(None, None, "", 0.0, [" ".join(str(exc).split())])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", A.AngleWarning)
        ja = A.from_recording(rec, side=inp.side)
    progress(0.9, "angles done")
    filled, n = RP.fill_gaps(ja.angles)
    notes = [f"side {ja.side} ({ja.marker_set} markers), GH {ja.gh_method}"]
    if n:
        notes.append(f"{n} samples in marker gaps interpolated")
    notes += [str(w.message).split(": ", 1)[-1] for w in caught[:3]]
    return DriveOutput(ja.time_s - ja.time_s[0], filled, ja.side, ja.rate_hz, notes)


def _resample(t_s, x, fps, frame_start):
    """(frames, x at the frames) for samples at times ``t_s`` onto scene frames (linear)."""
    if t_s.size < 2:
        raise SynergistError("drive arm: the trial has fewer than two samples")
    rate = 1.0 / np.median(np.diff(t_s))
    if abs(rate - fps) < 1e-6:
        return frame_start + np.arange(t_s.size, dtype=float), x
    frames = frame_start + np.arange(int(np.floor(t_s[-1] * fps + 1e-9)) + 1, dtype=float)
    t = (frames - frame_start) / fps
    return frames, {k: np.interp(t, t_s, v) for k, v in x.items()}


DEMO_LENGTHS_M = {"upper_arm": 0.30, "forearm": 0.26, "hand": 0.08}


def _segment_lengths(centres):
    """{"upper_arm", "forearm", "hand"}: median distances (m) between the joint centres."""
    seg = {"upper_arm": ("shoulder", "elbow"), "forearm": ("elbow", "wrist"), "hand": ("wrist", "hand")}
    return {s: float(np.median(np.linalg.norm(centres[b] - centres[a], axis=1))) for s, (a, b) in seg.items()}


def _marker_lengths(coll):
    """The arm's segment lengths from the joint centres of the marker collection ``coll`` (None: none found)."""
    if coll is None:
        return None
    try:
        labels, pos, _ = _collection_tracks(coll)
        return _segment_lengths(joint_centres(labels, pos))
    except SynergistError:
        return None


def drive_apply(context, inp, out, action_name=None):
    """The apply step of Drive Arm (main thread): pose the rig from the ISB angles and bake them
    into a new Action "<trial> arm" (assigned to the rig; no rig: a demo arm with the markers'
    segment lengths, else ``DEMO_LENGTHS_M``). When the markers have no ISB set (``out.angles``
    None): :func:`drive_arm_from_centres` on the collection. Returns (rig, action)."""
    rig = bpy.data.objects.get(inp.rig_name) if inp.rig_name else None
    coll = bpy.data.collections.get(inp.coll_name) if inp.coll_name else None
    if out.angles is None:
        if coll is None:
            raise SynergistError(f"{inp.path}: {out.notes[0]}")
        rig, action = drive_arm_from_centres(context, coll, rig, action_name)
        action["synergist_notes"] += f"; {out.notes[0]}"
        return rig, action
    if rig is None:
        rig = demo_rig.create_arm_rig(f"{inp.trial} arm", _marker_lengths(coll) or DEMO_LENGTHS_M,
                                      collection=context.scene.collection)
    side = out.side if out.side == "L" and armature.has_arm(rig, "L") else "R"
    notes = list(out.notes)
    if out.side == "L" and side == "R":
        notes.append(f"left arm recorded, {rig.name} has no left arm: its mirror image drives the right arm")
    ab = armature.detect_arm(rig, side=side)
    rest = arm_pose.rest_arm(rig, ab, side)
    frames, ang = _resample(out.time_s, out.angles, inp.fps, inp.frame_start)
    local = RP.local_rotations(rest, ang)
    drv = arm_pose.driven(ab)
    drv.pop("clavicle", None)  # markers give no clavicle angle: it keeps its rest (or animation)
    action = arm_pose.new_action(rig, action_name or f"{inp.trial} arm", list(drv.values()))
    arm_pose.bake(rig, drv, local, frames, action, rest)
    action["synergist_markers"] = inp.coll_name
    action["synergist_file"] = inp.path
    action["synergist_convention"] = RP.CONVENTION
    action["synergist_rest_pose"] = rest.describe()
    action["synergist_notes"] = "; ".join(notes + rest.notes)
    action["synergist_side"] = side
    rig["synergist_rest_pose"] = rest.describe()
    fcurves.assign(rig, action)
    scene = context.scene
    scene.frame_start = min(scene.frame_start, int(frames[0]))
    scene.frame_end = max(scene.frame_end, int(np.ceil(frames[-1])))
    return rig, action


def drive_arm_from_markers(context, coll, rig=None, action_name=None, out=None):
    """Bake the ISB joint angles of the markers in ``coll`` onto ``rig`` (made if None) into a
    new Action "<trial> arm"; ``out``: the angles already computed (:func:`drive_compute`, e.g.
    in Import Mocap's worker), else computed here. Returns (rig, action)."""
    inp = drive_gather(context, coll, None, rig)
    if out is None:
        out = drive_compute(inp)
    return drive_apply(context, inp, out, action_name)


def drive_arm_from_centres(context, coll, rig=None, action_name=None):
    """Bake the arm bones of ``rig`` (made if None) from the markers in collection ``coll``
    by constraints to the joint centres (the fallback without thorax markers).

    Adds joint-centre empties to ``coll``, constrains the bones to them, evaluates every frame,
    keys the resulting local rotations (and the upper arm's location) into a new Action
    "<trial> arm" assigned to the rig, and removes the constraints. Returns (rig, action).
    """
    scene = context.scene
    labels, pos, frames = _collection_tracks(coll)
    centres = joint_centres(labels, pos)
    trial = coll.name[:-len(" markers")] if coll.name.endswith(" markers") else coll.name
    lengths = _segment_lengths(centres)
    if rig is None:
        rig = demo_rig.create_arm_rig(f"{trial} arm", lengths, shoulder_m=tuple(centres["shoulder"][0]),
                                      collection=scene.collection)
    bones = _arm_bones(rig)
    targets = {}
    for joint in JOINTS:
        targets[joint] = key_empty(context, f"{trial}:{joint}_centre", frames, centres[joint], coll, size=0.05)
    # Constraints towards the centres.
    added = []
    pb0 = rig.pose.bones[bones[0]]
    c = pb0.constraints.new("COPY_LOCATION")
    c.target = targets["shoulder"]
    added.append((pb0, c))
    for bone, joint in zip(bones, ("elbow", "wrist", "hand")):
        pb = rig.pose.bones[bone]
        c = pb.constraints.new("DAMPED_TRACK")
        c.target, c.track_axis = targets[joint], "TRACK_Y"
        added.append((pb, c))
    for name in bones:
        rig.pose.bones[name].rotation_mode = "XYZ"
    if fcurves.active_action(rig) is not None:
        rig.animation_data.action = None
    # Evaluate and collect the constrained pose as local (basis) transforms. Other collections
    # are excluded from the view layer meanwhile, so each frame evaluates only this arm.
    excluded = _exclude_others(context, {coll, *rig.users_collection})
    n = frames.size
    rot = np.zeros((len(bones), n, 3))
    loc = np.zeros((n, 3))
    prev = [None] * len(bones)
    frame_now = scene.frame_current
    try:
        for k, f in enumerate(frames):
            scene.frame_set(int(np.floor(f)), subframe=float(f - np.floor(f)))
            ev = rig.evaluated_get(context.evaluated_depsgraph_get())
            for b, name in enumerate(bones):
                basis = rig.convert_space(pose_bone=rig.pose.bones[name], matrix=ev.pose.bones[name].matrix,
                                          from_space="POSE", to_space="LOCAL")
                e = basis.to_euler("XYZ", prev[b]) if prev[b] is not None else basis.to_euler("XYZ")
                prev[b] = e  # Euler-compatible with the previous frame: no 2 pi jumps
                rot[b, k] = tuple(e)
                if b == 0:
                    loc[k] = tuple(basis.to_translation())
    finally:
        for lc in excluded:
            lc.exclude = False
        for pb, c in added:
            pb.constraints.remove(c)
        scene.frame_set(frame_now)
    action = fcurves.new_action(action_name or f"{trial} arm")
    action.use_fake_user = True
    fcurves.assign(rig, action)
    for b, name in enumerate(bones):
        bpath = f'pose.bones["{name}"]'
        for axis in range(3):
            fc = fcurves.ensure(action, f"{bpath}.rotation_euler", axis, group=name, id_data=rig)
            fcurves.write_keys(fc, frames, rot[b, :, axis], interpolation="LINEAR")
        if b == 0:
            for axis in range(3):
                fc = fcurves.ensure(action, f"{bpath}.location", axis, group=name, id_data=rig)
                fcurves.write_keys(fc, frames, loc[:, axis], interpolation="LINEAR")
    action["synergist_markers"] = coll.name
    action["synergist_notes"] = "joint centres, lab-fixed (no thorax markers: not ISB angles)"
    return rig, action


def trial_name(filepath):
    """A trial name from a file name (the stem, spaces and dots replaced by '_')."""
    return re.sub(r"[\s.]+", "_", os.path.splitext(os.path.basename(filepath))[0])


def load_markers(paths, progress):
    """dict path -> read_markers(path) for the C3D files among ``paths`` (no bpy: the compute
    step of the Import Mocap job; ``progress(fraction, message)`` raises errors.Cancelled)."""
    out = {}
    c3d = [p for p in paths if os.path.splitext(p)[1].lower() == ".c3d"]
    for k, path in enumerate(c3d):
        progress(k / max(1, len(c3d)), os.path.basename(path))
        if not os.path.isfile(path):
            raise SynergistError(f"{path}: no such C3D file")
        out[path] = read_markers(path)
    return out


MocapInputs = namedtuple("MocapInputs", "paths drive_arm")
MocapLoaded = namedtuple("MocapLoaded", "markers angles")
MocapLoaded.__doc__ = ("markers {path: read_markers(path)} and, with Drive arm, angles {path: "
                       "DriveOutput} of the C3D files: the Import Mocap job's worker results.")


def load_mocap(inputs, progress):
    """The compute step of the Import Mocap job (no bpy): the markers of the C3D files among
    ``inputs.paths`` and, when ``inputs.drive_arm``, their ISB angles (:func:`drive_compute`),
    so the apply step only builds objects and bakes. ``progress`` raises errors.Cancelled."""
    n = 2 if inputs.drive_arm else 1
    markers = load_markers(inputs.paths, lambda f, m: progress(f / n, m))
    angles = {}
    if inputs.drive_arm:
        for k, path in enumerate(markers):
            sub = lambda f, m, k=k: progress(0.5 + 0.5 * (k + f) / max(1, len(markers)), f"{os.path.basename(path)}: {m}")  # noqa: E731
            angles[path] = drive_compute(DriveInputs(path, "", "", "", 0.0, 1.0, "auto"), sub)
    return MocapLoaded(markers, angles)


def import_files(context, paths, rate_mode="AUTO", drive_arm=False, armature=None,
                 bvh_axes=("-Z", "Y"), loaded=None, angles=None, scale="AUTO", notes=None):
    """Import each file by its extension; returns a list of (path, what was made).

    ``bvh_axes``: (forward, up) of BVH files (("-Z", "Y") for the usual Y-up BVH; ("Y", "Z")
    for files from Blender's own exporter). ``loaded``: :func:`load_markers` of the paths;
    ``angles``: their Drive Arm results (:func:`load_mocap`; computed here when missing).
    ``armature``: the rig Drive Arm bakes onto (None: a new stick arm; the operators resolve
    the user's character with :func:`drive_target`). ``scale``: BVH/FBX import scale
    (:func:`import_bvh`). The scene range ends as the imported clips' span; ``notes`` (a list)
    gets the rate, unit and range lines.
    """
    made, spans = [], []
    notes = [] if notes is None else notes
    loaded = loaded or {}
    for path in paths:
        ext = os.path.splitext(path)[1].lower()
        mine = []
        if ext == ".bvh":
            rig = import_bvh(context, path, rate_mode, axis_forward=bvh_axes[0], axis_up=bvh_axes[1],
                             scale=scale, notes=mine)
            made.append((path, rig.name))
        elif ext == ".fbx":
            rigs = import_fbx(context, path, rate_mode, scale=scale, notes=mine)
            made.append((path, ", ".join(r.name for r in rigs)))
        elif ext == ".c3d":
            coll = import_c3d_markers(context, path, rate_mode, trial=trial_name(path), data=loaded.get(path),
                                      notes=mine)
            made.append((path, coll.name))
            for rec in settings(context).extract.recordings:
                if os.path.abspath(rec.filepath) == os.path.abspath(path):
                    rec.markers = coll.name
            if drive_arm:
                rig, action = drive_arm_from_markers(context, coll, armature, out=(angles or {}).get(path))
                made.append((path, f"{rig.name} / {action.name}"))
        else:
            raise SynergistError(f"{path}: unknown mocap type {ext!r} (expected .bvh, .fbx or .c3d)")
        notes += [n for n in mine if not n.startswith("Scene range") or len(paths) == 1]
        spans.append((context.scene.frame_start, context.scene.frame_end))
    if len(spans) > 1:
        note = set_clip_range(context.scene, min(a for a, _ in spans), max(b for _, b in spans))
        notes.append(note.replace("(the clip)", "(the clips)"))
    return made


def marker_collection(context):
    """The markers Drive Arm reads: the active recording's marker collection, else the scene's
    last C3D marker collection (one with ``synergist_file``); None without one."""
    s = settings(context).extract
    if len(s.recordings):
        rec = s.recordings[min(s.recording_index, len(s.recordings) - 1)]
        coll = bpy.data.collections.get(rec.markers) if rec.markers else None
        if coll is not None:
            return coll
    found = [c for c in context.scene.collection.children_recursive if c.get("synergist_file")]
    return found[-1] if found else None


def drive_target(context, new_arm=False):
    """The armature Drive Arm bakes onto: the picked character (Import > Armature), else the
    active armature; None (a new stick arm) only when asked for with ``new_arm``, otherwise a
    one-line error naming what to pick."""
    picked = settings(context).extract.armature
    if picked is not None:
        return picked
    active = getattr(context, "active_object", None)
    if active is not None and active.type == "ARMATURE":
        return active
    if new_arm:
        return None
    raise SynergistError("Drive Arm: no character to drive: pick its armature in Import > Armature (or make "
                         "it the active object), or tick New stick arm")
