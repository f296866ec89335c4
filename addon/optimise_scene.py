"""Optimise the controls' c_i F-curves so the simulated arm matches the rig's keyed rotations.

Targets: the frames at which the target Action keys a rotation channel of a mapped bone (only
keyed frames count), converted to hinge angles with addon/armature.py's convention. Methods:

- "KEYFRAMES" (``sim.optimise.optimise_keys``): the values of the c_i keys are the decision
  variables; between keys a curve is the PCHIP interpolant of ``sim/keys.py``, and the new
  keys are written with the Bezier handles of ``keys.bezier_handles`` so Blender evaluates the
  same curve. When the curves have different key counts, every curve is keyed at the union of
  their key frames first (values from the curve itself, so the start curves barely change).
- "STEPWISE" (``sim.stepwise.optimise_stepwise``): the thesis's per-step optimisation and
  activation filter; the dense result is reduced to keys with the scene's key tolerance.

Like simulate_scene: :func:`gather` (main thread), :func:`compute` (bpy-free, worker),
:func:`apply` (main thread). The apply step keeps the previous curves in the backup Action
``<action> backup`` (a copy, fake user), pushes undo steps around the rewrite (ed.undo works
even in background bpy 5.0, memfile undo), rewrites the c_i curves, re-simulates and bakes
the sim Action, and draws the original vs new c_i picture. :func:`restore_backup` copies the
backup's curves back (the undo path that always works). A cancelled run applies nothing.
"""

from collections import namedtuple

import numpy as np

import bpy

from . import armature, controls as ctl, fcurves, simulate_scene
from .sim_properties import bone_axes
from ..errors import SynergistError
from ..sim import description as sim_desc
from ..sim import keys as simkeys

BACKUP_SUFFIX = " backup"
BACKUP_KEY = "synergist_backup_of"  # on a backup Action: the name of the Action it backs up
PICTURE = "Synergist c_i optimised"

OptInputs = namedtuple("OptInputs", "sim method key_frames key_values target_idx target_q weights dofs "
                                    "action_name frame_start frames_per_sample key_tol max_iter")
OptInputs.__doc__ = ("sim: simulate_scene.SimInputs; key_frames / key_values (N x K, sample "
                     "indices at sim.rate_hz / values 0..1); target_idx (M,) int samples, target_q "
                     "(M x 3) rad; weights (3,); dofs tuple; action_name the controls Action; "
                     "frame_start and frames_per_sample map samples to scene frames; max_iter of the keyframe solver.")


def backup_name(action_name):
    return f"{action_name}{BACKUP_SUFFIX}"


def _synergy_curves(obj, action):
    n = ctl.n_of(obj)
    out = []
    for i in range(1, n + 1):
        fc = fcurves.find(action, ctl.path(ctl.synergy_prop(i)), id_data=obj)
        if fc is None or len(fc.keyframe_points) == 0:
            raise SynergistError(f"Action {action.name}: synergy_{i} has no keys to optimise")
        out.append(fc)
    return out


def gather(scene, method=None):
    """Read the optimisation inputs from the scene (main thread)."""
    s = scene.synergist_sim
    inp = simulate_scene.gather(scene)
    if not inp.target_name:
        raise SynergistError(f"scene {scene.name}: no target Action to match (pick one in the Simulation panel)")
    rig = bpy.data.objects[inp.rig_name]
    obj = bpy.data.objects[inp.controls_name]
    action = fcurves.active_action(obj)
    if action is None:
        raise SynergistError(f"{obj.name}: has no active Action with synergy curves")
    fps = scene.render.fps / scene.render.fps_base
    fs = float(scene.frame_start)
    per_sample = fps / inp.rate_hz  # scene frames per simulation sample
    # Keys of the c_i (scene frames -> samples)
    keys = [fcurves.read_keys(fc) for fc in _synergy_curves(obj, action)]
    if len({len(f) for f, _ in keys}) == 1 and all(np.array_equal(f, keys[0][0]) for f, _ in keys):
        frames = keys[0][0]
        values = np.stack([v for _, v in keys])
    elif len({len(f) for f, _ in keys}) == 1:
        frames = np.stack([f for f, _ in keys])
        values = np.stack([v for _, v in keys])
    else:
        frames = np.unique(np.concatenate([f for f, _ in keys]))
        values = np.stack([fcurves.evaluate(fc, frames) for fc in _synergy_curves(obj, action)])
    key_frames = (np.broadcast_to(frames, values.shape) - fs) / per_sample
    # Targets: keyed frames of the mapped bones inside the simulated range
    bmap = armature.bone_map(rig, inp.bones, bone_axes(s))
    target = bpy.data.actions[inp.target_name]
    kf = armature.keyed_frames(bmap, target)
    kf = kf[(kf >= inp.frames[0]) & (kf <= inp.frames[-1])]
    if kf.size < 2:
        raise SynergistError(f"Action {target.name}: fewer than 2 keyed rotation frames of the arm bones "
                             f"{', '.join(inp.bones)} in frames {inp.frames[0]:g}-{inp.frames[-1]:g}")
    idx = np.rint((kf - fs) / per_sample).astype(int)
    idx, first = np.unique(idx, return_index=True)
    target_q = armature.target_angles(bmap, target, kf[first])
    dofs = tuple(d for d, on in zip(sim_desc.DOFS, s.opt_dofs) if on)
    if not dofs:
        raise SynergistError("optimise: no DoF selected to match (tick shoulder, elbow or wrist)")
    return OptInputs(inp, method or s.opt_method, np.array(key_frames), np.clip(values, 0.0, 1.0), idx,
                     target_q, tuple(float(w) for w in s.opt_weights), dofs, action.name, fs, per_sample,
                     float(scene.synergist.key_tolerance), int(s.opt_max_iter))


def compute(inp, progress=None, cancelled=None, max_iter=None):
    """Run the optimiser (bpy-free; ``max_iter`` overrides the scene's). Returns its result
    (``sim.optimise.OptResult`` / ``sim.stepwise.StepResult``; ``.cancelled`` when cancelled)."""
    max_iter = inp.max_iter if max_iter is None else int(max_iter)
    model = simulate_scene.model_for(inp.sim.desc)
    T = inp.sim.sim_frames.size
    if inp.method == "STEPWISE":
        from ..sim import stepwise

        W = inp.sim.W
        if not np.allclose(W, W[:1]):
            raise SynergistError("optimise: the stepwise method needs time-invariant weights (W is keyed over time)")
        return stepwise.optimise_stepwise(model, W[0], np.clip(inp.sim.C, 0, 1), inp.target_idx, inp.target_q,
                                          rate_hz=inp.sim.rate_hz, weights=inp.weights, dofs=inp.dofs,
                                          q0=inp.sim.q0, qd0=inp.sim.qd0, progress=progress, cancel=cancelled)
    if inp.method != "KEYFRAMES":
        raise SynergistError(f"optimise: unknown method {inp.method!r} (KEYFRAMES or STEPWISE)")
    from ..sim import optimise

    return optimise.optimise_keys(model, inp.sim.W, inp.key_frames, inp.key_values, inp.target_idx,
                                  inp.target_q, rate_hz=inp.sim.rate_hz, n_frames=T, weights=inp.weights,
                                  dofs=inp.dofs, C_orig=inp.sim.C, max_iter=max_iter, q0=inp.sim.q0,
                                  qd0=inp.sim.qd0, progress=progress, cancel=cancelled)


def make_backup(obj, action):
    """Copy ``action`` into ``<action> backup`` (replacing an older backup); fake user."""
    name = backup_name(action.name)
    old = bpy.data.actions.get(name)
    if old is not None:
        bpy.data.actions.remove(old)
    backup = action.copy()
    for key in list(backup.keys()):  # not a trial Action of its own
        if key.startswith("synergist"):
            del backup[key]
    backup.name = name
    backup[BACKUP_KEY] = action.name
    backup.use_fake_user = True
    return backup


def restore_backup(obj, action=None):
    """Copy the c_i and weight curves of ``<action> backup`` back into ``action`` (default:
    the controls' active Action). Returns the backup Action."""
    action = action or fcurves.active_action(obj)
    backup = bpy.data.actions.get(backup_name(action.name)) if action else None
    if backup is None:
        raise SynergistError(f"{obj.name}: no backup Action '{backup_name(getattr(action, 'name', '?'))}' to restore")
    for fc in fcurves.all_fcurves(backup, obj):
        if fc.data_path.startswith(('["synergy_', '["weight_')):
            dst = fcurves.ensure(action, fc.data_path, fc.array_index, group=fc.group.name if fc.group else None,
                                 id_data=obj)
            fcurves.copy_keys(fc, dst)
    return backup


def _undo_push(message):
    try:
        bpy.ops.ed.undo_push(message=message)
    except RuntimeError:  # no undo stack (e.g. undo disabled): the backup Action remains
        pass


def _new_curves(inp, res):
    """(scene frames per curve (N x K), values (N x K)) of the optimised c_i."""
    if hasattr(res, "key_values"):
        frames = inp.frame_start + np.asarray(res.key_frames, dtype=float) * inp.frames_per_sample
        return frames, np.asarray(res.key_values)
    t = np.arange(res.C.shape[1], dtype=float)
    out_f, out_v = [], []
    for c in res.C:
        idx = simkeys.reduce_keys(t, c, inp.key_tol)
        out_f.append(inp.frame_start + t[idx] * inp.frames_per_sample)
        out_v.append(c[idx])
    return out_f, out_v


def picture(C_before, C_after, rate_hz):
    """RGBA plot of the original and the new c_i against time (s)."""
    from ..analysis import plots

    t = np.arange(C_before.shape[1]) / rate_hz
    series = {}
    for i in range(C_before.shape[0]):
        series[f"C{i + 1}"] = (t, C_before[i])
        series[f"C{i + 1} NEW"] = (t, C_after[i])
    return plots.line_plot(series, title="ORIGINAL VS NEW C", xlabel="T (S)", size=(360, 220), ylim=(0.0, 1.0))


def apply(scene, inp, res, undo=True):
    """Write the optimised curves (main thread); returns the backup Action, or None when the
    result is cancelled (then nothing changes)."""
    if res is None or res.cancelled:
        return None
    obj = bpy.data.objects[inp.sim.controls_name]
    action = bpy.data.actions[inp.action_name]
    if undo:
        _undo_push("Before Synergist optimise")
    backup = make_backup(obj, action)
    frames, values = _new_curves(inp, res)
    for i in range(len(values)):
        ctl.set_coefficient_keys(obj, action, i + 1, frames[i], values[i])
    # Not ctl.mark_written: the optimised curves count as user edits, so a re-extraction keeps them.
    s = scene.synergist_sim
    s.opt_r2_before = [res.r2_before.get(d, float("nan")) for d in sim_desc.DOFS]
    s.opt_r2_after = [res.r2_after.get(d, float("nan")) for d in sim_desc.DOFS]
    s.opt_has_result, s.opt_seconds = True, float(res.seconds)
    _, _, C_new = ctl.sample_synergies(obj, inp.sim.sim_frames)
    try:
        from . import previews

        s.opt_image = previews.image_from_rgba(PICTURE, picture(inp.sim.C, C_new, inp.sim.rate_hz)).name
    except (ImportError, SynergistError):
        s.opt_image = ""
    simulate_scene.simulate_scene(scene)
    if undo:
        _undo_push("Synergist optimise")
    return bpy.data.actions[backup.name]


def optimise_scene(scene, method=None, max_iter=None):
    """Gather, optimise and apply synchronously (headless). Returns (backup Action, result)."""
    inp = gather(scene, method)
    res = compute(inp, max_iter=max_iter)
    return apply(scene, inp, res), res


def apply_job(scene, inp, job):
    """The apply step of a background run: nothing unless the Job finished, uncancelled."""
    if not job.done or job.error is not None or job.cancelled() or job.result is None:
        return None
    return apply(scene, inp, job.result)
