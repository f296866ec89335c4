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


def target_samples(keyed, frame_start, per_sample, n_samples, what):
    """(sample indices (M,) int, their scene frames (M,)) of the optimisation targets: every
    keyed scene frame in ``keyed`` on its nearest of the ``n_samples`` simulation samples
    (``per_sample`` scene frames each from ``frame_start``: any scene rate against the simulation
    rate, e.g. 360 fps on 100 Hz samples; a key past the last sample counts on the last), and,
    past the last key and before the first, samples at the keys' median spacing where the target
    holds its end pose (an F-curve is constant beyond its keys, and so is what the animator
    sees: the arm holds the last keyed pose instead of drifting). The targets are evaluated at
    the returned frames (the samples' own times). ``what`` names the Action in the error."""
    keyed = np.asarray(keyed, dtype=float)
    idx = np.unique(np.clip(np.rint((keyed - frame_start) / per_sample), 0, n_samples - 1).astype(int))
    if idx.size < 2:
        raise SynergistError(f"{what}: fewer than 2 keyed rotation frames on distinct simulation samples "
                             f"({idx.size} of {n_samples})")
    step = max(1, int(np.median(np.diff(idx))))
    hold = np.concatenate([np.arange(idx[0] - step, -1, -step)[::-1], np.arange(idx[-1] + step, n_samples, step)])
    idx = np.union1d(idx, hold).astype(int)
    return idx, frame_start + idx * per_sample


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
    frame, scene frames per sample, note) of the c_i curves of ``inp`` (a simulation gather: the
    thesis arm's or MyoArm's): the user's own keys at their own frames (``key_step`` 0, the
    panel's default); ``key_step`` > 0 re-keys every ``key_step`` samples from the dense C (the
    command line's --key-step). ``note``: one line saying how the keys were re-keyed ('' when
    they are the user's as they are). Refuses a scene without a target Action."""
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
    note = ""  # the user's keys as they are
    if len({len(f) for f, _ in keys}) == 1 and all(np.array_equal(f, keys[0][0]) for f, _ in keys):
        frames = keys[0][0]
        values = np.stack([v for _, v in keys])
    elif len({len(f) for f, _ in keys}) == 1:
        frames = np.stack([f for f, _ in keys])
        values = np.stack([v for _, v in keys])
    else:
        frames = np.unique(np.concatenate([f for f, _ in keys]))
        values = np.stack([fcurves.evaluate(fc, frames) for fc in synergy_curves(obj, action)])
        note = (f"the c_i curves have {'/'.join(str(len(f)) for f, _ in keys)} keys: each is keyed at the union "
                f"of their {frames.size} frames first (your keys stay in the backup Action)")
    key_frames = (np.broadcast_to(frames, values.shape) - fs) / per_sample
    if key_step > 0:  # keys every key_step samples (as the CLI's --key-step), from the dense C
        from ...sim.keys import key_grid as every_n

        kf_s = every_n(inp.C.shape[1], key_step)
        values = inp.C[:, kf_s]
        key_frames = np.broadcast_to(kf_s.astype(float), values.shape).copy()
        note = (f"Key step {key_step}: the c_i are re-keyed every {key_step} samples ({kf_s.size} keys per curve; "
                f"your keys stay in the backup Action)")
    return action, key_frames, values, fs, per_sample, note
