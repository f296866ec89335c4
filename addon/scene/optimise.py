"""Optimise the controls' c_i F-curves so the simulated arm matches the rig's keyed rotations.

Targets: the frames at which the target Action keys a rotation channel of a mapped bone (only
keyed frames count), converted to hinge angles with addon/scene/armature.py's convention. Methods:

- "KEYFRAMES" (``sim.thesis.optimise.optimise_keys``): the values of the c_i keys are the decision
  variables; between keys a curve is the PCHIP interpolant of ``sim/keys.py``, and the new
  keys are written with the Bezier handles of ``keys.bezier_handles`` so Blender evaluates the
  same curve. When the curves have different key counts, every curve is keyed at the union of
  their key frames first (values from the curve itself, so the start curves barely change).
- "STEPWISE" (``sim.thesis.stepwise.optimise_stepwise``): the thesis's per-step optimisation and
  activation filter; the dense result is reduced to keys with the scene's key tolerance.

Like simulate_scene: :func:`gather` (main thread), :func:`compute` (bpy-free, worker:
``workflows.reoptimise.optimise_coefficients``, the computation ``synergist optimise --blend`` runs
too, after :func:`gather_blend`), :func:`apply` (main thread). Settings: the scene's
Optimisation properties (their defaults are ``defaults.OPTIMISE``); the keyframe method keeps
the c_i close to the given dense curves (``C_orig`` = the sampled C). The apply step first stashes the previous curves as a new
backup Action (``addon/scene/backups.py``: fake user, newest first, up to the preferences'
limit), pushes undo steps around the rewrite (ed.undo works even in background bpy 5.0,
memfile undo), rewrites the c_i curves, re-simulates and bakes the sim Action, and draws the
original vs new c_i picture. :func:`restore_backup` copies a backup's curves back (the undo
path that always works). A cancelled run applies nothing.
"""

from collections import namedtuple

import numpy as np

import bpy

from . import armature, backups, coefficient_keys, controls as ctl, simulate as simulate_scene
from ..bridge import fcurves
from ..props.sim import bone_axes
from ...errors import SynergistError
from ..jobs import as_progress
from ..props import preferences
from ...sim.thesis import description as sim_desc
from ...sim import keys as simkeys
from ..props import settings

PICTURE = "Synergist c_i optimised"
REPORT_KEY = "synergist_optimise_report"  # JSON of the last MyoArm optimisation, on the controls' Action

OptInputs = namedtuple("OptInputs", "sim method key_frames key_values target_idx target_q weights dofs "
                                    "action_name frame_start frames_per_sample key_tol max_iter threads "
                                    "reg_orig reg_effort key_step seed target_name", defaults=(0, 0, ""))
OptInputs.__doc__ = ("sim: simulate_scene.SimInputs; key_frames / key_values (N x K, sample "
                     "indices at sim.rate_hz / values 0..1); target_idx (M,) int samples, target_q "
                     "(M x 3) rad; weights (3,); dofs tuple; action_name the controls Action; "
                     "frame_start and frames_per_sample map samples to scene frames; max_iter of the keyframe solver; "
                     "threads of the rollouts (the worker-threads preference); reg_orig / reg_effort the "
                     "regularisation weights; key_step (0: the curves' own keys); seed (recorded).")


def gather(scene, method=None, *, key_step=None, max_iter=None, reg_orig=None, reg_effort=None,
           threads=None, seed=None):
    """Read the optimisation inputs from the scene (main thread). Each keyword left None takes
    the scene's Optimisation setting (``threads``: the worker-threads preference; ``seed``:
    ``defaults.OPTIMISE``); the command line passes the options it was given."""
    from ... import defaults

    s = settings(scene).sim
    key_step = int(s.opt_key_step) if key_step is None else key_step
    if not isinstance(key_step, int) or isinstance(key_step, bool) or key_step < 0:
        raise SynergistError(f"optimise: key step {key_step!r} must be a whole number of frames >= 0 "
                             f"(0: the curves' own keys)")
    if s.model == "myoarm":  # MyoArm: addon/scene/arms/myoarm/optimise.py
        from .arms.myoarm import optimise as optimise_myoarm

        return optimise_myoarm.gather(scene, key_step=key_step, max_iter=max_iter, reg_orig=reg_orig,
                                      reg_effort=reg_effort, threads=threads, seed=seed)
    inp = simulate_scene.gather(scene)
    rig = bpy.data.objects[inp.rig_name]
    action, key_frames, values, fs, per_sample = coefficient_keys.read(scene, inp, key_step)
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
    # The given keys as they are (no clipping: the optimiser's bounds reach above them)
    return OptInputs(inp, method or s.opt_method, np.array(key_frames), np.array(values, dtype=float), idx,
                     target_q, tuple(coefficient_keys.typed(w) for w in s.opt_weights), dofs, action.name, fs, per_sample,
                     float(settings(scene).extract.key_tolerance),
                     int(s.opt_max_iter) if max_iter is None else max_iter,
                     preferences.worker_threads() if threads is None else threads,
                     coefficient_keys.typed(s.opt_reg_orig) if reg_orig is None else reg_orig,
                     coefficient_keys.typed(s.opt_reg_effort) if reg_effort is None else reg_effort,
                     key_step, defaults.OPTIMISE["seed"] if seed is None else seed, target.name)


def gather_blend(path, trial=None, method=None, **overrides):
    """:func:`gather` on the .blend ``path`` ('' = the file Blender has open), for ``synergist
    optimise --blend``: the controls' active Action against the scene's target Action, as the
    Optimise button sees them. ``trial`` picks another trial Action of the controls (matched to
    the Action "<trial> mocap" when there is one, the demo's naming); the file's active Actions
    and target are put back afterwards. ``overrides``: :func:`gather`'s keywords."""
    from .. import blend_inputs

    scene = blend_inputs.open_scene(path)
    if not trial:
        return gather(scene, method, **overrides)
    obj = simulate_scene.find_controls(scene)
    actions = {a.get(ctl.TRIAL_KEY, {}).get("trial", a.name): a for a in ctl.trial_actions(obj)}
    if trial not in actions:
        raise SynergistError(f"{path or bpy.data.filepath}: no trial named {trial!r} on {obj.name} "
                             f"(it has {', '.join(actions) or 'none'})")
    s = settings(scene).sim
    saved_action, saved_target = fcurves.active_action(obj), s.target_action
    try:
        fcurves.assign(obj, actions[trial])
        mocap = bpy.data.actions.get(f"{trial} mocap")
        if mocap is not None:
            s.target_action = mocap
        return gather(scene, method, **overrides)
    finally:
        if saved_action is not None:
            fcurves.assign(obj, saved_action)
        if s.target_action != saved_target:
            s.target_action = saved_target


def compute(inp, progress=None, max_iter=None):
    """Run the optimiser (bpy-free; ``max_iter`` overrides the scene's):
    ``workflows.reoptimise.optimise_coefficients`` on :func:`gather`'s inputs, the one computation of
    the Optimise operator and of ``synergist optimise --blend``. Returns its result
    (``sim.thesis.optimise.OptResult`` / ``sim.thesis.stepwise.StepResult``); raises errors.Cancelled when
    ``progress`` (a jobs.Progress) is cancelled."""
    from ...workflows import reoptimise

    if getattr(inp, "kind", "thesis") == "myoarm":
        from .arms.myoarm import optimise as optimise_myoarm

        return optimise_myoarm.compute(inp, progress, max_iter)
    progress = as_progress(progress)
    if inp.method not in ("KEYFRAMES", "STEPWISE"):
        raise SynergistError(f"optimise: unknown method {inp.method!r} (KEYFRAMES or STEPWISE)")
    return reoptimise.optimise_coefficients(
        simulate_scene.model_for(inp.sim.desc), inp.sim.W, inp.sim.C, inp.key_frames, inp.key_values,
        inp.target_idx, inp.target_q, opt_settings(inp, max_iter), method=inp.method, rate_hz=inp.sim.rate_hz,
        q0=inp.sim.q0, qd0=inp.sim.qd0, progress=progress, cancel=progress.cancelled)


def opt_settings(inp, max_iter=None):
    """The ``sim.thesis.optimise.OptimiseSettings`` of :func:`gather`'s inputs."""
    from ...sim.thesis import optimise

    return optimise.OptimiseSettings(weights=inp.weights, dofs=inp.dofs,
                                     max_iter=inp.max_iter if max_iter is None else int(max_iter),
                                     threads=inp.threads, reg_orig=inp.reg_orig, reg_effort=inp.reg_effort,
                                     seed=inp.seed)


def make_backup(obj, action):
    """Stash ``action``'s current curves as a new backup Action (``backups.stash``)."""
    return backups.stash(action, "Optimise", obj.id_type)


def restore_backup(obj, action=None, backup=None):
    """Copy the curves of ``backup`` (default: the newest backup of ``action``, itself by
    default the controls' active Action) back into the Action it was taken from; the
    current curves are stashed first. Returns the backup Action."""
    action = action or fcurves.active_action(obj)
    if backup is None:
        found = backups.backups(action.name) if action is not None else []
        if not found:
            raise SynergistError(f"{obj.name}: no backup of Action '{getattr(action, 'name', '?')}' to restore")
        backup = found[0]
    backups.restore(backup, obj)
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
    from ...analysis import plots

    t = np.arange(C_before.shape[1]) / rate_hz
    series = {}
    for i in range(C_before.shape[0]):
        series[f"c{i + 1}"] = (t, C_before[i])
        series[f"c{i + 1} new"] = (t, C_after[i])
    return plots.line_plot(series, title="Original vs new c$_i$", xlabel="Time (s)", ylabel="c$_i$",
                           size=(360, 220), ylim=(0.0, 1.0))


def apply(scene, inp, res, undo=True):
    """Write the optimised curves (main thread); returns the backup Action."""
    obj = bpy.data.objects[inp.sim.controls_name]
    action = bpy.data.actions[inp.action_name]
    if undo:
        _undo_push("Before Synergist optimise")
    backup = make_backup(obj, action)
    frames, values = _new_curves(inp, res)
    for i in range(len(values)):
        ctl.set_coefficient_keys(obj, action, i + 1, frames[i], values[i])
    # Not ctl.mark_written: the optimised curves count as user edits, so a re-extraction keeps them.
    s = settings(scene).sim
    shown = sim_desc.DOFS
    if getattr(inp, "kind", "thesis") == "myoarm":  # the panel's shoulder / elbow / wrist rows; all 7 on the Action
        from .arms.myoarm import optimise as optimise_myoarm

        shown = optimise_myoarm.SHOWN
        action[REPORT_KEY] = optimise_myoarm.report(res)
    elif REPORT_KEY in action.keys():
        del action[REPORT_KEY]
    s.opt_r2_before = [res.r2_before.get(d, float("nan")) for d in shown]
    s.opt_r2_after = [res.r2_after.get(d, float("nan")) for d in shown]
    s.opt_has_result, s.opt_seconds = True, float(res.seconds)
    _, _, C_new = ctl.sample_synergies(obj, inp.sim.sim_frames)
    try:
        from ..bridge import previews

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

