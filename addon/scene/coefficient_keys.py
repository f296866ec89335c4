"""The c_i keys that Optimise starts from, read from the controls' active Action (both arm models).

:func:`read` gives the key frames (simulation samples) and values of every synergy curve, on
one common set of frames where the curves differ, or re-keyed every ``key_step`` samples
from the dense C; :func:`typed` reads a float property as the number the user typed.
"""

import bpy
import numpy as np

from . import controls as ctl
from ..bridge import fcurves
from ...errors import SynergistError


def synergy_curves(obj, action):
    """The F-curves synergy_1..N of the controls object `obj` in `action` (each with keys)."""
    n = ctl.n_of(obj)
    out = []
    for i in range(1, n + 1):
        fc = fcurves.find(action, ctl.path(ctl.synergy_prop(i)), id_data=obj)
        if fc is None or len(fc.keyframe_points) == 0:
            raise SynergistError(f"Action {action.name}: synergy_{i} has no keys to optimise")
        out.append(fc)
    return out


def typed(value):
    """A float property's value as the number typed (Blender stores float32: 0.01 -> 0.0099999998),
    so the scene's defaults equal ``defaults.OPTIMISE`` exactly, as on the command line."""
    return float(str(np.float32(value)))


def read(scene, inp, key_step):
    """(controls' Action, key frames (N x K or K,) in samples, values (N x K), first scene
    frame, scene frames per sample) of the c_i curves of ``inp`` (a simulation gather: the
    thesis arm's or MyoArm's); ``key_step`` > 0 re-keys every ``key_step`` samples from the
    dense C. Refuses a scene without a target Action."""
    if not inp.target_name:
        raise SynergistError(f"scene {scene.name}: no target Action to match (pick one in the Simulation panel)")
    obj = bpy.data.objects[inp.controls_name]
    action = fcurves.active_action(obj)
    if action is None:
        raise SynergistError(f"{obj.name}: has no active Action with synergy curves")
    fps = scene.render.fps / scene.render.fps_base
    fs = float(scene.frame_start)
    per_sample = fps / inp.rate_hz  # scene frames per simulation sample
    # Keys of the c_i (scene frames -> samples)
    keys = [fcurves.read_keys(fc) for fc in synergy_curves(obj, action)]
    if len({len(f) for f, _ in keys}) == 1 and all(np.array_equal(f, keys[0][0]) for f, _ in keys):
        frames = keys[0][0]
        values = np.stack([v for _, v in keys])
    elif len({len(f) for f, _ in keys}) == 1:
        frames = np.stack([f for f, _ in keys])
        values = np.stack([v for _, v in keys])
    else:
        frames = np.unique(np.concatenate([f for f, _ in keys]))
        values = np.stack([fcurves.evaluate(fc, frames) for fc in synergy_curves(obj, action)])
    key_frames = (np.broadcast_to(frames, values.shape) - fs) / per_sample
    if key_step > 0:  # keys every key_step samples (as the CLI's --key-step), from the dense C
        from ...sim.keys import key_grid as every_n

        kf_s = every_n(inp.C.shape[1], key_step)
        values = inp.C[:, kf_s]
        key_frames = np.broadcast_to(kf_s.astype(float), values.shape).copy()
    return action, key_frames, values, fs, per_sample
