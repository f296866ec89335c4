"""Optimise the controls' c_i F-curves so the simulated arm matches the rig's keyed poses, through
the arm's room (``arms.arm_room``: addon/scene/arms/thesis/optimise.py, the three hinge angles;
addon/scene/arms/myoarm/optimise.py, MyoArm's seven coordinates).

Targets: the frames at which the target Action keys a rotation channel of an arm bone, each on
its nearest simulation sample (any scene rate: 360 fps is 3.6 frames a 100 Hz sample), plus,
after the last key (and before the first), samples where the target holds its end pose, as
Blender shows it: the arm holds the last keyed pose instead of drifting
(``coefficient_keys.target_samples``); converted to the arm's angles. Score: the r^2 per DoF that
the panel, the operator and ``optimise --blend`` report is Simulate's (every scene frame against
the target Action, :func:`scored`): "before" is the Simulate just shown. Methods (the thesis arm;
MyoArm optimises the keys):

- "KEYFRAMES" (``sim.thesis.optimise.optimise_keys``): the values of the user's c_i keys, at
  their own frames, are the decision variables (Key step 0, the panel's default; n > 0 re-keys
  every n samples first, as the command line's --key-step, and says so); between keys a curve is
  the PCHIP interpolant of ``sim/keys.py``, and the new keys are written with the Bezier handles
  of ``keys.bezier_handles`` so Blender evaluates the same curve. When the curves have different
  key frames, every curve is keyed at the union of their key frames first (values from the curve
  itself) and the panel says so; the user's keys stay in the backup Action.
- "STEPWISE" (``sim.thesis.stepwise.optimise_stepwise``): the thesis's per-step optimisation and
  activation filter; the dense result is reduced to keys with the scene's key tolerance.

Like simulate_scene: :func:`gather` (main thread), :func:`compute` (bpy-free, worker: the room's;
the thesis arm's is ``workflows.reoptimise.optimise_coefficients``, the computation ``synergist
optimise --blend`` runs too, after ``addon/blend_inputs.py: gather_blend``), :func:`apply` (main thread). Settings: the scene's
Optimisation properties (their defaults are ``defaults.OPTIMISE``); the keyframe method keeps
the c_i close to the given dense curves (``C_orig`` = the sampled C). The apply step first stashes the previous curves as a new
backup Action (``addon/scene/backups.py``: fake user, newest first, up to the preferences'
limit), pushes undo steps around the rewrite (ed.undo works even in background bpy 5.0,
memfile undo), rewrites the c_i curves, re-simulates and bakes the sim Action, and draws the
original vs new c_i picture. :func:`restore_backup` copies a backup's curves back (the undo
path that always works). A cancelled run applies nothing.
"""

import numpy as np

import bpy

from . import backups, controls as ctl, simulate as simulate_scene
from .arms import arm_room
from .arms.thesis import optimise as thesis
from ..bridge import fcurves
from ...errors import SynergistError
from ...sim import keys as simkeys
from ..props import settings

PICTURE = "Synergist c_i optimised"
REPORT_KEY = "synergist_optimise_report"  # JSON of the last MyoArm optimisation, on the controls' Action

OptInputs, opt_settings = thesis.OptInputs, thesis.opt_settings  # the thesis arm's, for their callers


def gather(scene, method=None, *, key_step=None, max_iter=None, reg_orig=None, reg_effort=None,
           threads=None, seed=None, warm=False):
    """Read the optimisation inputs from the scene (main thread): the simulation inputs, then the
    arm room's. Each keyword left None takes the scene's Optimisation setting (``threads``: the
    worker-threads preference; ``seed``: ``defaults.OPTIMISE``); the command line passes the
    options it was given. ``warm``: the room may start from its last solve after a small edit
    (MyoArm: ``arms/myoarm/optimise.warm_start``; the Optimise operator asks for it, the command
    line does not, so ``optimise --blend`` is the same cold solve every time)."""
    s = settings(scene).sim
    key_step = int(s.opt_key_step) if key_step is None else key_step
    if not isinstance(key_step, int) or isinstance(key_step, bool) or key_step < 0:
        raise SynergistError(f"optimise: key step {key_step!r} must be a whole number of frames >= 0 "
                             f"(0: the curves' own keys)")
    inp = arm_room(scene).optimise.gather(scene, simulate_scene.gather(scene), method, key_step=key_step,
                                          max_iter=max_iter, reg_orig=reg_orig, reg_effort=reg_effort,
                                          threads=threads, seed=seed)
    return inp._replace(warm=bool(warm)) if "warm" in inp._fields else inp


def compute(inp, progress=None, max_iter=None):
    """Run the arm room's optimiser on :func:`gather`'s inputs (bpy-free; ``max_iter`` overrides the
    scene's): the one computation of the Optimise operator and of ``synergist optimise --blend``.
    Returns its result (``sim.thesis.optimise.OptResult`` / ``sim.thesis.stepwise.StepResult``,
    ``sim.myoarm.optimise.OptResult``); raises errors.Cancelled when ``progress`` (a jobs.Progress)
    is cancelled."""
    room = arm_room(inp)
    return scored(room, inp, room.optimise.compute(inp, progress, max_iter))


def scored(room, inp, res):
    """``res`` with r^2 per DoF on Simulate's basis (every scene frame against the target Action,
    ``room.simulate.compute``): ``r2_before`` the scene's c_i as Simulate just scored them,
    ``r2_after`` the new keys as Blender will evaluate them (``_new_curves``, as :func:`apply` writes
    them: within the controls' ranges 0..c_max_i of :func:`key_max`, which hold the optimiser's
    keys as they are, so the same C as the optimiser's). The optimiser's own figures at its target samples move to ``r2_targets_before``
    / ``r2_targets_after``. So the panel, the operator and ``synergist optimise --blend`` report
    one score, the one Simulate shows (for the DoF the optimiser matched). Unchanged when Simulate
    has no score (no target angles)."""
    sim_inp = inp.sim._replace(paths=False) if "paths" in inp.sim._fields else inp.sim
    before = room.simulate.compute(sim_inp).r2
    if before is None:
        return res
    frames, values = _new_curves(inp, res)
    hi = key_max(res, values)
    C_new = np.vstack([simkeys.curve_from_keys(np.asarray(frames[i], dtype=float),
                                               np.clip(np.asarray(values[i], dtype=float), 0.0, hi[i]),
                                               np.asarray(inp.sim.sim_frames, dtype=float))
                       for i in range(len(values))])
    after = room.simulate.compute(sim_inp._replace(C=C_new)).r2
    res.r2_targets_before, res.r2_targets_after = dict(res.r2_before), dict(res.r2_after)
    res.r2_before = {d: before[d] for d in res.r2_targets_before}  # the DoF the optimiser matched
    res.r2_after = {d: after[d] for d in res.r2_targets_after}
    return res


def key_max(res, values):
    """(N,) the upper ends of the controls' c_i ranges for the new keys ``values`` (N x K): the
    optimiser's bounds c_max_i in the controls' units (``res.c_max``, where it has them), at
    least 1 and the keys' own largest value (the optimiser's keys are never clipped)."""
    top = np.array([np.max(np.asarray(v, dtype=float), initial=0.0) for v in values])
    c_max = getattr(res, "c_max", None)
    c_max = np.ones(top.size) if c_max is None else np.asarray(c_max, dtype=float).ravel()
    return np.maximum.reduce([np.ones(top.size), c_max, top])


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
        frames = np.broadcast_to(frames, np.shape(res.key_values))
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
                           size=(360, 220), ylim=(0.0, max(1.0, float(np.max(C_before)), float(np.max(C_after)))))


def apply(scene, inp, res, undo=True):
    """Write the optimised curves (main thread); returns the backup Action."""
    obj = bpy.data.objects[inp.sim.controls_name]
    action = bpy.data.actions[inp.action_name]
    if undo:
        _undo_push("Before Synergist optimise")
    backup = make_backup(obj, action)
    frames, values = _new_curves(inp, res)
    hi = key_max(res, values)
    for i in range(len(values)):  # each c_i's range raised to the optimiser's c_max_i first: no clip
        ctl.set_coefficient_keys(obj, action, i + 1, frames[i], values[i], c_max=hi[i])
    # Not ctl.mark_written: the optimised curves count as user edits, so a re-extraction keeps them.
    s = settings(scene).sim
    room = arm_room(inp)
    shown = room.optimise.SHOWN  # the panel's shoulder / elbow / wrist rows
    text = room.optimise.report(res)  # MyoArm: all 7 DoF on the Action
    if text is not None:
        action[REPORT_KEY] = text
    elif REPORT_KEY in action.keys():
        del action[REPORT_KEY]
    s.opt_r2_before = [res.r2_before.get(d, float("nan")) for d in shown]
    s.opt_r2_after = [res.r2_after.get(d, float("nan")) for d in shown]
    s.opt_has_result, s.opt_seconds = True, float(res.seconds)
    s.opt_note = getattr(inp, "note", "")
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

