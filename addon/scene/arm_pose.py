"""Anatomical arm poses onto a character rig (the Blender side of ``sim/rig_pose.py``).

- :func:`detect`: the driven bones of the right arm, the chest bone (the thorax the angles are
  relative to) and the finger knuckles (the palm's radial direction) of Rigify, Mixamo,
  CMU/BVH, Unreal and the demo rig (``armature.detect_arm_bones`` plus the clavicle and chest
  names below); the demo rig has no chest bone (the thorax is the armature's axes).
- :func:`rest_arm`: the rig's rest pose as a ``rig_pose.RestArm`` (T-pose, A-pose or arms down,
  detected and named, its ISB angles measured).
- :func:`bake`: local rotations -> keys (LINEAR, the bones' own rotation modes) through
  ``addon/bridge/fcurves.py`` into an Action; :func:`new_action` makes a NEW Action (a copy of
  the rig's current one, so the rest of the body keeps its animation, without the driven
  bones' transform curves): the user's Action is never written.
- *Drive Arm* (:func:`drive_gather` -> :func:`drive_compute` in a worker: the C3D's ISB angles
  by ``analysis.angles.from_c3d``, as the ``angles`` verb -> :func:`drive_apply`: resample onto
  the marker empties' frames, pose, bake into "<trial> arm"). A left arm's angles (mirrored to
  read as a right arm's by ``analysis.angles``) drive the rig's left arm, posed as the mirror
  image of a right arm (``rig_pose.mirrored``); a rig without a left arm gets them on its right
  arm, and the Action's notes say so.
- :func:`evaluated_pose`: armature-space rotations of bones from the evaluated depsgraph (the
  pose Blender shows, constraints and drivers included): what tests measure.
"""

import os
from collections import namedtuple

import numpy as np

import bpy

from . import armature
from ..bridge import fcurves
from ...errors import SynergistError
from ...sim import rig_pose as RP

# Candidate names (namespace "prefix:" and case ignored), in priority order.
CLAVICLE_NAMES = ("shoulder.R", "DEF-shoulder.R", "ORG-shoulder.R", "RightShoulder", "clavicle_r",
                  "RightCollar", "Clavicle.R", "Shoulder.R", "collar.R")
CHEST_NAMES = ("chest", "spine.003", "DEF-spine.003", "ORG-spine.003", "Spine2", "Spine3", "spine_03",
               "Chest", "Spine1", "UpperChest", "spine.002", "Spine")
INDEX_WORDS = ("index",)
PINKY_WORDS = ("pinky", "little")

ArmBones = namedtuple("ArmBones", "kind chest clavicle upper_arm forearm hand index pinky")
ArmBones.__doc__ = ("Driven bone names of a rig's right arm (clavicle, chest, index and pinky may "
                    "be '' when the rig has none) and the detected rig kind.")

SEG_OF = {"clavicle": "clavicle", "upper_arm": "humerus", "forearm": "forearm", "hand": "hand"}


def _base(name):
    return name.rsplit(":", 1)[-1].lower()


def _ancestors(bone):
    out, b = [], bone.parent
    while b is not None:
        out.append(b)
        b = b.parent
    return out


def _knuckle(hand, words):
    """The shallowest descendant of ``hand`` whose name contains one of ``words``."""
    best = None
    stack = [(c, 1) for c in hand.children]
    while stack:
        b, depth = stack.pop()
        if any(w in _base(b.name) for w in words) and (best is None or depth < best[1]):
            best = (b, depth)
        stack.extend((c, depth + 1) for c in b.children)
    return best[0].name if best else ""


def left_name(name):
    """The left-side name of a right-side bone name (.R -> .L, Right -> Left, _r -> _l)."""
    for a, b in ((".R", ".L"), ("_R", "_L"), ("Right", "Left"), ("right", "left")):
        if a in name:
            return name.replace(a, b)
    return name[:-2] + "_l" if name.endswith("_r") else name


def _find_arm(rig, side):
    """(kind, (upper arm, forearm, hand)) of the rig's ``side`` arm from armature.RIG_PATTERNS."""
    if side == "R":
        return armature.detect_arm_bones(rig)
    by_base = {}
    for b in rig.data.bones:
        by_base.setdefault(_base(b.name), b.name)
    for kind, names in armature.RIG_PATTERNS:
        found = [by_base.get(left_name(n).lower()) for n in names]
        if all(found):
            return kind, tuple(found)
    raise SynergistError(f"armature {rig.name}: no left arm found (looked for e.g. upper_arm.L, "
                         "mixamorig:LeftArm, LeftArm)")


def detect(rig, bones=None, side="R"):
    """:data:`ArmBones` of armature ``rig``'s ``side`` ("R" or "L") arm; ``bones``: (upper arm,
    forearm, hand) names from the panel (empty: auto-detect; right arm only)."""
    if side == "R":
        bmap = armature.bone_map(rig, bones)
        kind, names = bmap.kind, bmap.bones
    else:
        kind, names = _find_arm(rig, side)
    data = rig.data.bones
    upper = data[names[0]]
    wanted = {(n if side == "R" else left_name(n)).lower() for n in CLAVICLE_NAMES}
    clav = ""
    for anc in _ancestors(upper)[:3]:
        if _base(anc.name) in wanted:
            clav = anc.name
            break
    root = data[clav] if clav else upper
    chest = ""
    anc = _ancestors(root)
    for name in CHEST_NAMES:
        hit = [a for a in anc if _base(a.name) == name.lower()]
        if hit:
            chest = hit[0].name
            break
    if not chest and anc:  # an unnamed parent: the bone the arm hangs from is the thorax
        chest = anc[0].name
    hand = data[names[2]]
    return ArmBones(kind, chest, clav, *names, _knuckle(hand, INDEX_WORDS), _knuckle(hand, PINKY_WORDS))


def has_arm(rig, side):
    try:
        _find_arm(rig, side)
        return True
    except SynergistError:
        return False


def _m3(bone):
    return np.array(bone.matrix_local.to_3x3(), dtype=float)


def driven(ab):
    """{segment: bone name} of the bones an arm pose writes (the clavicle only when present)."""
    out = {"clavicle": ab.clavicle} if ab.clavicle else {}
    out.update(humerus=ab.upper_arm, forearm=ab.forearm, hand=ab.hand)
    return out


def rest_arm(rig, ab, side="R"):
    """``rig_pose.RestArm`` of the rig's rest pose (armature space); a left arm (``side`` "L") as
    the right arm it mirrors (``rig_pose.mirrored``)."""
    data = rig.data.bones
    drv = driven(ab)
    by_name = {v: k for k, v in drv.items()}
    bones = {}
    for seg, name in drv.items():
        b = data[name]
        parent_seg, parent_rest = None, np.eye(3)
        for anc in _ancestors(b):  # the nearest driven ancestor (bones between keep their rest)
            if anc.name in by_name:
                parent_seg, parent_rest = by_name[anc.name], _m3(anc)
                break
        bones[seg] = RP.BoneRest(name, _m3(b), np.array(b.head_local), np.array(b.tail_local), parent_rest, parent_seg)
    chest = chest_rest = None
    if ab.chest:
        c = data[ab.chest]
        chest, chest_rest = (np.array(c.head_local), np.array(c.tail_local)), _m3(c)
    knuckles = None
    if ab.index and ab.pinky:
        knuckles = (np.array(data[ab.index].head_local), np.array(data[ab.pinky].head_local))
    if side == "L":
        return RP.mirrored(bones, chest=chest, knuckles=knuckles, chest_rest=chest_rest)
    return RP.rest_arm(bones, chest=chest, knuckles=knuckles, chest_rest=chest_rest)


def rest_line(rig, bones=None):
    """One line for the panels: the detected rest pose and the thorax bone (or the error)."""
    try:
        ab = detect(rig, bones)
        rest = rest_arm(rig, ab)
        return f"{ab.kind} rig, {rest.describe()}; thorax: {ab.chest or 'armature axes'}"
    except SynergistError as exc:
        return " ".join(str(exc).split())


# ---------------------------------------------------------------- Actions

def _transform_paths(bone):
    return {f'pose.bones["{bone}"].{p}' for p in ("rotation_euler", "rotation_quaternion", "rotation_axis_angle",
                                                    "location", "scale")}


def new_action(rig, name, names):
    """A NEW Action ``name`` for ``rig``: a copy of its current Action (other bones keep their
    animation) without the transform curves of the bones ``names``; the current one is untouched."""
    current = fcurves.active_action(rig)
    action = current.copy() if current is not None else fcurves.new_action(name)
    for key in list(action.keys()):
        if key.startswith("synergist"):
            del action[key]
    action.name = name
    action.use_fake_user = True
    fcurves.fcurve_collection(action, rig, ensure=True)
    paths = set()
    for n in names:
        paths |= _transform_paths(n)
    for fc in list(fcurves.all_fcurves(action, rig)):
        if fc.data_path in paths:
            fcurves.remove(action, fc, rig)
    return action


def bake(rig, drv, local, frames, action, rest=None):
    """Key ``local`` {segment: T x 3 x 3 local rotations} on the bones ``drv`` {segment: name}
    at scene ``frames`` into ``action`` (LINEAR, each bone's own rotation mode). ``rest``: the
    RestArm the rotations were computed on (a mirrored left arm's are turned back first)."""
    frames = np.asarray(frames, dtype=float)
    if rest is not None:
        local = RP.unmirror_local(rest, local)
    for seg, name in drv.items():
        pb = rig.pose.bones[name]
        mode = pb.rotation_mode
        path, k = armature.rotation_channels(mode)
        values = armature.quats_to_values(RP.quaternions(local[seg]), mode)
        for i in range(k):
            fc = fcurves.ensure(action, f'pose.bones["{name}"].{path}', index=i, group=name, id_data=rig)
            fcurves.write_keys(fc, frames, values[:, i], interpolation="LINEAR")
    return action


def evaluated_pose(context, rig, names, frames):
    """{name: T x 3 x 3} armature-space rotations of pose bones ``names`` at ``frames``, read
    from the evaluated depsgraph (the pose Blender draws), then the scene frame is restored."""
    scene = context.scene
    now = scene.frame_current
    out = {n: np.empty((len(frames), 3, 3)) for n in names}
    try:
        for k, f in enumerate(frames):
            scene.frame_set(int(np.floor(f)), subframe=float(f - np.floor(f)))
            ev = rig.evaluated_get(context.evaluated_depsgraph_get())
            for n in names:
                out[n][k] = np.array(ev.pose.bones[n].matrix.to_3x3(), dtype=float)
    finally:
        scene.frame_set(now)
    return out


def evaluated_matrices(context, rig, bone, frames):
    """(world T x 4 x 4, armature-space T x 4 x 4) matrices of pose bone ``bone`` ('' : the rig
    object itself, armature space identity) at ``frames`` from the evaluated depsgraph."""
    scene = context.scene
    now = scene.frame_current
    world = np.empty((len(frames), 4, 4))
    arm = np.broadcast_to(np.eye(4), (len(frames), 4, 4)).copy()
    try:
        for k, f in enumerate(frames):
            scene.frame_set(int(np.floor(f)), subframe=float(f - np.floor(f)))
            ev = rig.evaluated_get(context.evaluated_depsgraph_get())
            mw = np.array(ev.matrix_world, dtype=float)
            if bone:
                arm[k] = np.array(ev.pose.bones[bone].matrix, dtype=float)
            world[k] = mw @ arm[k]
    finally:
        scene.frame_set(now)
    return world, arm


def moves(rig, bone):
    """Whether the rig object or pose bone ``bone`` (or an ancestor) may move over time: keyed,
    driven or constrained (False: one evaluation stands for every frame)."""
    ad = rig.animation_data
    names = {bone} | ({a.name for a in _ancestors(rig.data.bones[bone])} if bone else set())
    if ad is not None and ad.drivers and len(ad.drivers):
        return True
    if rig.constraints or rig.parent is not None:
        return True
    if any(len(rig.pose.bones[n].constraints) for n in names if n):
        return True
    action = ad.action if ad is not None else None
    if action is None:
        return False
    for fc in fcurves.all_fcurves(action, rig):
        p = fc.data_path
        if not p.startswith("pose.bones"):
            if p in ("location", "rotation_euler", "rotation_quaternion", "rotation_axis_angle", "scale",
                     "delta_location", "delta_rotation_euler", "delta_rotation_quaternion"):
                return True
        elif p.split('"')[1] in names:
            return True
    return False


def measured_angles(context, rig, ab, rest, frames):
    """ISB angles {dof: (T,) rad} of the rig's evaluated pose at ``frames`` and the elbow
    flexion from the bones' long axes alone ("elbow_long_axis")."""
    drv = driven(ab)
    names = list(drv.values()) + ([ab.chest] if ab.chest else [])
    ev = evaluated_pose(context, rig, names, frames)
    pose = {seg: RP.mirror_pose(rest, ev[drv[seg]]) for seg in RP.ARM_SEGMENTS}
    out = RP.measure(rest, pose, RP.mirror_pose(rest, ev[ab.chest]) if ab.chest else None)
    out["elbow_long_axis"] = RP.long_axis_angle(pose["humerus"][:, :, 1], pose["forearm"][:, :, 1]) - \
        abs(rest.rest_angles["elbow_flexion"])
    return out


# ---------------------------------------------------------------- Drive Arm (job steps)

DriveInputs = namedtuple("DriveInputs", "path rig_name trial coll_name fps frame_start side")
DriveOutput = namedtuple("DriveOutput", "time_s angles side rate_hz notes")


def _first_frame(coll, default):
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
        detect(rig)  # a rig without a right arm fails here, before the worker runs
    trial = coll.name[:-len(" markers")] if coll is not None and coll.name.endswith(" markers") else \
        os.path.splitext(os.path.basename(path))[0]
    fps = scene.render.fps / scene.render.fps_base
    return DriveInputs(path, rig.name if rig is not None else "", trial, coll.name if coll is not None else "",
                       float(fps), _first_frame(coll, scene.frame_start), side)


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


def drive_apply(context, inp, out, action_name=None, lengths=None):
    """Pose the rig from the angles and bake them into a new Action "<trial> arm" (assigned to
    the rig; no rig: a demo arm with segment ``lengths`` m). Returns (rig, action).
    ``out.angles`` None (no ISB marker set): addon/scene/mocap.py's ``drive_apply`` falls back."""
    from . import rig as demo_rig

    if out.angles is None:
        raise SynergistError(f"{inp.path}: {out.notes[0]}")
    rig = bpy.data.objects.get(inp.rig_name) if inp.rig_name else None
    if rig is None:
        rig = demo_rig.create_arm_rig(f"{inp.trial} arm", lengths or DEMO_LENGTHS_M,
                                      collection=context.scene.collection)
    side = out.side if out.side == "L" and has_arm(rig, "L") else "R"
    notes = list(out.notes)
    if out.side == "L" and side == "R":
        notes.append(f"left arm recorded, {rig.name} has no left arm: its mirror image drives the right arm")
    ab = detect(rig, side=side)
    rest = rest_arm(rig, ab, side)
    frames, ang = _resample(out.time_s, out.angles, inp.fps, inp.frame_start)
    local = RP.local_rotations(rest, ang)
    drv = driven(ab)
    drv.pop("clavicle", None)  # markers give no clavicle angle: it keeps its rest (or animation)
    action = new_action(rig, action_name or f"{inp.trial} arm", list(drv.values()))
    bake(rig, drv, local, frames, action, rest)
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


