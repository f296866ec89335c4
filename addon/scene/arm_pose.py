"""Anatomical arm poses onto a character rig (the Blender side of ``sim/rig_pose.py``).

- The driven bones (clavicle, upper arm, forearm, hand), the chest bone and the knuckles come from
  the one rig detector, ``armature.detect_arm``.
- :func:`rest_arm`: the rig's rest pose as a ``rig_pose.RestArm`` (T-pose, A-pose or arms down,
  detected and named, its ISB angles measured).
- :func:`bake`: local rotations -> keys (LINEAR, the bones' own rotation modes) through
  ``addon/bridge/fcurves.py`` into an Action; :func:`new_action` makes a NEW Action (a copy of
  the rig's current one, so the rest of the body keeps its animation, without the driven
  bones' transform curves): the user's Action is never written.
- :func:`evaluated_pose`: armature-space rotations of bones from the evaluated depsgraph (the
  pose Blender shows, constraints and drivers included): what tests measure.

*Drive Arm* (the C3D's ISB angles posed with these) lives in addon/scene/mocap.py; MyoArm's bake
in addon/scene/arms/myoarm/simulate.py.
"""

import numpy as np

import bpy

from . import armature
from ..bridge import fcurves
from ...errors import SynergistError
from ...sim import rig_pose as RP

SEG_OF = {"clavicle": "clavicle", "upper_arm": "humerus", "forearm": "forearm", "hand": "hand"}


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
        for anc in armature.ancestors(b):  # the nearest driven ancestor (bones between keep their rest)
            if anc.name in by_name:
                parent_seg, parent_rest = by_name[anc.name], _m3(anc)
                break
        bones[seg] = RP.BoneRest(name, _m3(b), np.array(b.head_local, dtype=float), np.array(b.tail_local, dtype=float), parent_rest, parent_seg)
    chest = chest_rest = None
    if ab.chest:
        c = data[ab.chest]
        chest, chest_rest = (np.array(c.head_local, dtype=float), np.array(c.tail_local, dtype=float)), _m3(c)
    knuckles = None
    if ab.index and ab.pinky:
        knuckles = (np.array(data[ab.index].head_local, dtype=float), np.array(data[ab.pinky].head_local, dtype=float))
    if side == "L":
        return RP.mirrored(bones, chest=chest, knuckles=knuckles, chest_rest=chest_rest)
    return RP.rest_arm(bones, chest=chest, knuckles=knuckles, chest_rest=chest_rest)


def rest_line(rig, bones=None):
    """One line for the panels: the detected rest pose and the thorax bone (or the error)."""
    try:
        ab = armature.detect_arm(rig, bones)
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


def bake(rig, drv, local, frames, action, rest=None, fast=False, keep=0, previous=None, cache=None, upto=None):
    """Key ``local`` {segment: T x 3 x 3 local rotations} on the bones ``drv`` {segment: name}
    at scene ``frames`` into ``action`` (LINEAR, each bone's own rotation mode). ``rest``: the
    RestArm the rotations were computed on (a mirrored left arm's are turned back first).
    ``fast`` (live updates): curves that already hold one key per frame get only their key
    coordinates rewritten (``fcurves.set_key_values``). ``cache`` (a dict, filled): each bone's
    quaternions and values of this bake. ``previous`` (the ``cache`` of an earlier bake whose
    first ``keep`` frames' rotations equal these, e.g. the last live update's): those frames'
    quaternions and values are taken from it and the rest continue from them, the same values
    as converting every frame. ``upto`` (with ``previous``; None: every frame): the frames from
    ``upto`` on keep ``previous``'s quaternions and values too (a live update that simulated up to
    the shown frame first: its later frames are the last update's)."""
    frames = np.asarray(frames, dtype=float)
    if rest is not None:
        local = RP.unmirror_local(rest, local)
    upto = frames.size if upto is None or previous is None else int(upto)
    plan = {}  # bone: (mode, the previous bake's entry to continue or None, the rotations to convert)
    for seg, name in drv.items():
        mode = rig.pose.bones[name].rotation_mode
        old = previous.get(name) if previous is not None and (keep or upto < frames.size) else None
        if old is not None and old[2] == mode and old[0].shape[0] == frames.size:
            plan[name] = (mode, old, local[seg][keep:upto] if keep < upto else None)
        else:
            plan[name] = (mode, None, local[seg])
    todo = [name for name, p in plan.items() if p[2] is not None]
    converted = dict(zip(todo, RP.quaternions_of_many([plan[name][2] for name in todo])))  # one scipy call
    for seg, name in drv.items():
        mode, old, _ = plan[name]
        path, k = armature.rotation_channels(mode)
        if old is not None and name in converted:
            if keep:
                q_new = RP.hemisphere_continuous(np.concatenate([old[0][keep - 1:keep], converted[name]]))[1:]
                v_new = armature.quats_to_values(q_new, mode, after=old[1][keep - 1])
            else:
                q_new, v_new = converted[name], armature.quats_to_values(converted[name], mode)
            quats = np.concatenate([old[0][:keep], q_new, old[0][upto:]])
            values = np.concatenate([old[1][:keep], v_new, old[1][upto:]])
        elif old is not None:  # every frame unchanged
            quats, values = old[0], old[1]
        else:
            quats = converted[name]
            values = armature.quats_to_values(quats, mode)
        if cache is not None:
            cache[name] = (quats, values, mode)
        for i in range(k):
            fc = fcurves.ensure(action, f'pose.bones["{name}"].{path}', index=i, group=name, id_data=rig)
            if fast:
                fcurves.set_key_values(fc, frames, values[:, i], interpolation="LINEAR")
            else:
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
    names = {bone} | ({a.name for a in armature.ancestors(rig.data.bones[bone])} if bone else set())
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
