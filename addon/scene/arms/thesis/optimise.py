"""Optimise the c_i F-curves on the thesis arm, the room addon/scene/optimise.py looks up.

Targets: the frames at which the target Action keys a rotation channel of a mapped bone (only
keyed frames count), converted to hinge angles with addon/scene/armature.py's convention; the
Optimisation panel's shoulder / elbow / wrist rows are the arm's three DoF.

- :func:`gather` (main thread): the c_i keys (``coefficient_keys.read``), the targets, the
  scene's Optimisation settings (each keyword given overrides its setting);
- :func:`compute` (bpy-free, worker): ``workflows.reoptimise.optimise_coefficients``, the one
  computation of the Optimise operator and of ``synergist optimise --blend``;
- :func:`report`: None (the thesis arm's r^2 rows are the panel's); ``optimise.apply`` (shared)
  writes the keys.
"""

from collections import namedtuple

import numpy as np

import bpy

from ... import armature, coefficient_keys
from . import simulate as simulate_thesis
from ....jobs import as_progress
from ....props import preferences, settings
from ....props.sim import bone_axes
from .....errors import SynergistError
from .....sim.thesis import description as sim_desc

SHOWN = sim_desc.DOFS  # the panel's shoulder / elbow / wrist rows

OptInputs = namedtuple("OptInputs", "sim method key_frames key_values target_idx target_q weights dofs "
                                    "action_name frame_start frames_per_sample key_tol max_iter threads "
                                    "reg_orig reg_effort key_step seed target_name kind note",
                       defaults=(0, 0, "", "thesis", ""))
OptInputs.__doc__ = ("sim: the thesis room's SimInputs; key_frames / key_values (N x K, sample "
                     "indices at sim.rate_hz / values 0..c_max_i); target_idx (M,) int samples, target_q "
                     "(M x 3) rad; weights (3,); dofs tuple; action_name the controls Action; "
                     "frame_start and frames_per_sample map samples to scene frames; max_iter of the keyframe solver; "
                     "threads of the rollouts (the worker-threads preference); reg_orig / reg_effort the "
                     "regularisation weights; key_step (0: the curves' own keys); seed (recorded); kind: the arm's room; "
                     "note: how the c_i were re-keyed ('' : the user's keys as they are).")


def gather(scene, inp, method=None, *, key_step, max_iter=None, reg_orig=None, reg_effort=None, threads=None,
           seed=None):
    """Optimisation inputs from the simulation inputs ``inp`` (main thread); keywords as ``optimise.gather``."""
    from ..... import defaults

    s = settings(scene).sim
    rig = bpy.data.objects[inp.rig_name]
    action, key_frames, values, fs, per_sample, note = coefficient_keys.read(scene, inp, key_step)
    bmap = armature.bone_map(rig, inp.bones, bone_axes(s))
    target = bpy.data.actions[inp.target_name]
    kf = armature.keyed_frames(bmap, target)
    kf = kf[(kf >= inp.frames[0]) & (kf <= inp.frames[-1])]
    if kf.size < 2:
        raise SynergistError(f"Action {target.name}: fewer than 2 keyed rotation frames of the arm bones "
                             f"{', '.join(inp.bones)} in frames {inp.frames[0]:g}-{inp.frames[-1]:g}")
    idx, at = coefficient_keys.target_samples(kf, fs, per_sample, inp.sim_frames.size, f"Action {target.name}")
    target_q = armature.target_angles(bmap, target, at)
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
                     key_step, defaults.OPTIMISE["seed"] if seed is None else seed, target.name, note=note)


def opt_settings(inp, max_iter=None):
    """The ``sim.thesis.optimise.OptimiseSettings`` of :func:`gather`'s inputs."""
    from .....sim.thesis import optimise

    return optimise.OptimiseSettings(weights=inp.weights, dofs=inp.dofs,
                                     max_iter=inp.max_iter if max_iter is None else int(max_iter),
                                     threads=inp.threads, reg_orig=inp.reg_orig, reg_effort=inp.reg_effort,
                                     seed=inp.seed)


def compute(inp, progress=None, max_iter=None):
    """``workflows.reoptimise.optimise_coefficients`` on :func:`gather`'s inputs (bpy-free; ``max_iter``
    overrides the scene's). Returns ``sim.thesis.optimise.OptResult`` / ``sim.thesis.stepwise.StepResult``;
    raises errors.Cancelled when ``progress`` (a jobs.Progress) is cancelled."""
    from .....workflows import reoptimise

    progress = as_progress(progress)
    if inp.method not in ("KEYFRAMES", "STEPWISE"):
        raise SynergistError(f"optimise: unknown method {inp.method!r} (KEYFRAMES or STEPWISE)")
    k = unit_scale(inp.sim.W)
    res = reoptimise.optimise_coefficients(
        simulate_thesis.model_for(inp.sim.desc), inp.sim.W / k, inp.sim.C * k[:, None], inp.key_frames,
        inp.key_values * k[:, None], inp.target_idx, inp.target_q, opt_settings(inp, max_iter), method=inp.method,
        rate_hz=inp.sim.rate_hz, q0=inp.sim.q0, qd0=inp.sim.qd0, progress=progress, cancel=progress.cancelled)
    res.C = res.C / k[:, None]  # back in the controls' units (a = W c unchanged)
    if hasattr(res, "key_values"):
        res.key_values = res.key_values / k[:, None]
    if getattr(res, "c_max", None) is not None:  # the keys' bounds too: the controls' ranges (optimise.apply)
        res.c_max = res.c_max / k
    return res


def unit_scale(W):
    """(N,) the norm of each synergy's six model-muscle weights (W: T x 6 x N, the largest over
    time; 1 for an all-zero column): the optimiser works on W / k and c k, as the command line's
    drive (``workflows.drive``: W's model rows at unit column norm, C scaled with them), so its
    closeness and effort terms and the keys' bounds do not depend on how W and c split their
    product a = W c, and the scene's keys give the command line's result."""
    norms = np.linalg.norm(np.asarray(W, dtype=float), axis=-2)
    norms = norms.max(axis=0) if norms.ndim == 2 else norms
    return np.where(norms > 0, norms, 1.0)


def report(res):
    """None: no report on the controls' Action (the panel's three rows are the thesis arm's DoF)."""
    return None


def blend_report(inp, results, **extra):
    """The JSON of ``synergist optimise --blend`` on :func:`gather`'s inputs and ``results``
    {"keyframes" | "stepwise": :func:`compute`'s}: ``workflows.reoptimise.scene_report``."""
    from .....workflows import reoptimise

    out = reoptimise.scene_report(results, inp.sim.C, inp.target_idx, inp.target_q, inp.sim.rate_hz,
                                  opt_settings(inp), **extra)
    for m, res in results.items():  # r2_before/after: Simulate's (optimise.scored); the optimiser's own too
        out[m].update({k: getattr(res, k) for k in ("r2_targets_before", "r2_targets_after") if hasattr(res, k)})
    return out
