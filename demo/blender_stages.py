"""Demo stages of the Blender-side simulation and optimisation (``demo/pipeline.py`` STAGES).

``blender_simulate``: on the demo scene (rig "DemoArm" with one "<trial> mocap" Action per
trial), pick the demo throw (``throw_7m_01``), show its mocap on the rig and its synergy
Action on the controls object, simulate into "DemoArm Synergist sim" and time a live update.
The controls come from the extraction stage; when no extraction ran, the planted W and C of
the ground truth are keyed instead (recorded as ``source`` in the report).
``blender_optimise``: optimise that throw's c_i keys (keyframe method) against the mocap,
keeping the previous curves in a backup Action, and re-simulate. Both leave their results in
the saved demo.blend.
"""

import time

import numpy as np

import bpy

from ..addon.scene import controls as ctl, live, optimise as optimise_scene, simulate as simulate_scene
from ..addon.scene.study import image_name, run_study
from ..addon.bridge import fcurves
from ..sim.thesis.description import DOFS
from ..sim.keys import reduce_keys
from . import data as demo_data, study as demo_study
from ..addon.props import settings

DEMO_TRIAL = demo_data.DEMO_TRIAL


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
        settings(scene).sim.target_action = mocap
    matches = [a for a in ctl.trial_actions(obj) if a.get(ctl.TRIAL_KEY, {}).get("trial") == trial]
    if matches:
        fcurves.assign(obj, matches[0])
    scene.frame_start, scene.frame_end = 1, n_frames


def stage_simulate(ctx):
    scene = bpy.context.scene
    truth = ctx.data["truth"]
    rig = bpy.data.objects[ctx.data.get("rig", "DemoArm")]
    settings(scene).extract.armature = rig
    trial = _trial_name(truth)
    obj = settings(scene).extract.controls
    source = "extracted"
    if obj is None:
        obj, source = _planted_controls(truth, trial), "planted (no extraction stage ran)"
    n_frames = np.asarray(truth["trials"][0]["angles_rad"]).shape[1]
    _select(scene, rig, obj, trial, n_frames)
    action, out = simulate_scene.simulate_scene(scene)
    from ..sim.thesis import model as sim_model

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
        "synergy_action": fcurves.active_action(obj).name, "target_action": settings(scene).sim.target_action.name,
        "sim_action": action.name, "model": "arm_from_rig.xml", "r2": out.r2, "sim_ms": round(out.seconds * 1000.0, 2),
        "live_update_ms_median": round(float(np.median(times)), 2), "seed": ctx.seed}
    ctx.log(f"blender simulate ({source}): r2 " + ", ".join(f"{d} {out.r2[d]:.4f}" for d in DOFS)
            + f"; live update {np.median(times):.1f} ms")


def stage_optimise(ctx):
    scene = bpy.context.scene
    if "blender_simulate" not in ctx.report:
        stage_simulate(ctx)
    backup, res = optimise_scene.optimise_scene(scene, method="KEYFRAMES")
    s = settings(scene).sim
    ctx.report["blender_optimise"] = {
        "trial": ctx.data.get("blender_trial"), "method": "KEYFRAMES", "backup_action": backup.name,
        "targets": "every keyed frame of the mocap", "r2_before": res.r2_before, "r2_after": res.r2_after,
        "r2_sim_after": dict(zip(DOFS, [float(v) for v in s.r2])), "iterations": res.iterations,
        "seconds": round(res.seconds, 3), "message": res.message, "seed": ctx.seed}
    ctx.log("blender optimise: r2 " + ", ".join(f"{d} {res.r2_before[d]:.3f} -> {res.r2_after[d]:.3f}"
                                                  for d in DOFS) + f" in {res.seconds:.1f} s")


def stage_study(ctx, n_subjects=4, trials_per_condition=3):
    """Demo stage: a synthetic study written as C3D files + manifest under OUT/study_files/,
    run through the Study panel's manifest route into the demo scene -> report["blender_study"]."""
    st_mem, _ = demo_study.make_study(n_subjects=n_subjects, trials_per_condition=trials_per_condition,
                                      seed=ctx.seed)
    manifest = demo_study.write_files(ctx.out / "study_files", st_mem)
    st = settings(bpy.context).study
    st.source, st.manifest_path, st.seed = "MANIFEST", str(manifest), ctx.seed
    summary = run_study(bpy.context, progress=lambda f, m="": ctx.log(f"blender study: {m}") if m else None)
    ctx.report["blender_study"] = dict(summary, manifest=str(manifest), subjects=st.subjects_used,
                                       trials=st.trials_used, seed=ctx.seed, seconds=round(st.seconds, 3),
                                       images=[image_name(f) for f in summary["figures"]])
