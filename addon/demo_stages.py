"""Demo stages of the Blender-side simulation and optimisation (``addon/verbs/demo.py`` STAGES).

``blender_simulate``: on the demo scene (rig "DemoArm" with one "<trial> mocap" Action per
trial), pick the demo throw (``throw_7m_01``), show its mocap on the rig and its synergy
Action on the controls object, simulate into "DemoArm Synergist sim" and time a live update.
The controls come from the extraction stage; when no extraction ran, the planted W and C of
the ground truth are keyed instead (recorded as ``source`` in the report).
``blender_optimise``: optimise that throw's c_i keys (keyframe method) against the mocap,
leaving "<action> backup", and re-simulate. Both leave their results in the saved demo.blend.
"""

import time

import numpy as np

import bpy

from . import controls as ctl, fcurves, live, optimise_scene, simulate_scene
from ..sim.description import DOFS
from ..sim.keys import reduce_keys

DEMO_TRIAL = "throw_7m_01"


def _trial_name(truth):
    names = [t["name"] for t in truth["trials"]]
    return DEMO_TRIAL if DEMO_TRIAL in names else names[-1]


def _planted_controls(truth, trial):
    tr = next(t for t in truth["trials"] if t["name"] == trial)
    W, C = np.asarray(truth["W"], dtype=float), np.asarray(tr["C"], dtype=float)
    obj = ctl.ensure_controls(bpy.context, "Demo", truth["muscles"], W.shape[1], W)
    action = ctl.trial_action(obj, trial, tr["condition"])
    fcurves.assign(obj, action)
    frames = 1.0 + np.arange(C.shape[1])
    idx = reduce_keys(frames, C, 0.01)
    for i in range(W.shape[1]):
        ctl.set_coefficient_keys(obj, action, i + 1, frames[idx], C[i, idx])
        for j, m in enumerate(ctl.muscles_of(obj)):
            ctl.set_weight_keys(obj, action, m, i + 1, [1.0], [W[j, i]])
    return obj


def _select(scene, rig, obj, trial, n_frames):
    mocap = bpy.data.actions.get(f"{trial} mocap")
    if mocap is not None:
        fcurves.assign(rig, mocap)
        scene.synergist_sim.target_action = mocap
    matches = [a for a in ctl.trial_actions(obj) if a.get(ctl.TRIAL_KEY, {}).get("trial") == trial]
    if matches:
        fcurves.assign(obj, matches[0])
    scene.frame_start, scene.frame_end = 1, n_frames


def stage_simulate(ctx):
    scene = bpy.context.scene
    truth = ctx.data["truth"]
    rig = bpy.data.objects[ctx.data.get("rig", "DemoArm")]
    scene.synergist.armature = rig
    trial = _trial_name(truth)
    obj = scene.synergist.controls
    source = "extracted"
    if obj is None:
        obj, source = _planted_controls(truth, trial), "planted (no extraction stage ran)"
    n_frames = np.asarray(truth["trials"][0]["angles_rad"]).shape[1]
    _select(scene, rig, obj, trial, n_frames)
    action, out = simulate_scene.simulate_scene(scene)
    from ..sim import model as sim_model

    sim_model.export_mjcf(simulate_scene.description(scene, simulate_scene.bone_map(scene, rig)),
                          ctx.out / "arm_from_rig.xml")
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        live.update_now(scene, force=True)
        times.append((time.perf_counter() - t0) * 1000.0)
    live.invalidate()
    ctx.data["blender_trial"] = trial
    ctx.report["blender_simulate"] = {
        "trial": trial, "source": source, "controls": obj.name,
        "synergy_action": fcurves.active_action(obj).name, "target_action": scene.synergist_sim.target_action.name,
        "sim_action": action.name, "model": "arm_from_rig.xml", "r2": out.r2, "sim_ms": round(out.seconds * 1000.0, 2),
        "live_update_ms_median": round(float(np.median(times)), 2), "seed": ctx.seed}
    ctx.log(f"blender simulate ({source}): r2 " + ", ".join(f"{d} {out.r2[d]:.4f}" for d in DOFS)
            + f"; live update {np.median(times):.1f} ms")


def stage_optimise(ctx):
    scene = bpy.context.scene
    if "blender_simulate" not in ctx.report:
        stage_simulate(ctx)
    backup, res = optimise_scene.optimise_scene(scene, method="KEYFRAMES")
    s = scene.synergist_sim
    ctx.report["blender_optimise"] = {
        "trial": ctx.data.get("blender_trial"), "method": "KEYFRAMES", "backup_action": backup.name,
        "targets": "every keyed frame of the mocap", "r2_before": res.r2_before, "r2_after": res.r2_after,
        "r2_sim_after": dict(zip(DOFS, [float(v) for v in s.r2])), "iterations": res.iterations,
        "seconds": round(res.seconds, 3), "message": res.message, "seed": ctx.seed}
    ctx.log("blender optimise: r2 " + ", ".join(f"{d} {res.r2_before[d]:.3f} -> {res.r2_after[d]:.3f}"
                                                  for d in DOFS) + f" in {res.seconds:.1f} s")
