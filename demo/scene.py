"""Demo stages that build the scene through the operators' code (``synergist demo``).

- :func:`stage_scene`: a fresh file; the demo arm keyed from the ground-truth angles (one
  Action "<trial> mocap" per trial, as the simulation stages expect); every trial's C3D
  markers imported as empties (Import Mocap operator, scene rate adapted to 100 Hz); an arm
  baked from the first trial's markers; the real upper-limb C3D (when ../shared/data is there)
  imported and its arm baked; a BVH round trip of the demo arm through Blender's exporter and
  the BVH import path; the EMG recordings added (Add EMG Recordings operator).
- :func:`stage_synergies`: the Extract Synergies operator (headless: it runs synchronously),
  then checks the result against the ground truth for the report.
"""

from pathlib import Path

import numpy as np

from ..errors import SynergistError
from ..addon.props import settings

REAL_C3D = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real" / "markers_analogs.c3d"


def ensure_registered():
    """Register the extension's classes when running from ``python -m synergist`` (through
    ``addon/blend_inputs.py``, the one module that calls the package root's ``register``)."""
    from ..addon import blend_inputs

    blend_inputs.ensure_registered()


def _check(result, what):
    """Operators report their own one-line errors; the demo turns a failure into a SynergistError."""
    if result != {"FINISHED"}:
        raise SynergistError(f"demo: {what} returned {sorted(result)}")


def new_empty_scene():
    """An empty file with the preferences (and so this extension) kept: unlike
    read_factory_settings, which would disable the extension inside a real Blender."""
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    ensure_registered()


def _op_files(paths):
    paths = [Path(p).resolve() for p in paths]
    return {"directory": str(paths[0].parent) + "/", "files": [{"name": p.name} for p in paths]}


def stage_scene(ctx):
    import bpy

    from ..addon.scene import rig as demo_rig, mocap as mocap_import
    from ..addon.bridge import fcurves

    new_empty_scene()
    truth = ctx.data["truth"]
    scene = bpy.context.scene
    s = settings(scene).extract
    s.character, s.seed, s.rate_mode = "Demo", ctx.seed, "ADAPT"
    files = [Path(truth["dir"]) / t["file"] for t in truth["trials"]]
    # Markers of every trial as empties (the operator's code path; the scene rate follows).
    res = bpy.ops.synergist.import_mocap(rate_mode="ADAPT", drive_arm=False, **_op_files(files))
    _check(res, "importing the demo markers")
    # The demo arm keyed from the ground-truth angles (the simulation stages' targets).
    rig = demo_rig.create_arm_rig("DemoArm", truth["segment_lengths_m"])
    actions = []
    for trial in truth["trials"]:
        action = fcurves.new_action(f"{trial['name']} mocap")
        action.use_fake_user = True
        demo_rig.key_arm_angles(rig, action, trial["angles_rad"].T)
        actions.append(action.name)
    fcurves.assign(rig, bpy.data.actions[actions[0]])
    s.armature = rig
    # Marker-only mocap to joint rotations: an arm baked from the first trial's markers.
    first = truth["trials"][0]
    marker_rig, baked = mocap_import.drive_arm_from_markers(
        bpy.context, bpy.data.collections[f"{first['name']} markers"])
    q_true = first["angles_rad"][1]
    frames = 1.0 + np.arange(q_true.size)
    elbow = fcurves.evaluate(fcurves.find(baked, 'pose.bones["forearm.R"].rotation_euler', 0,
                                          id_data=marker_rig), frames)
    report = {"rig": rig.name, "mocap_actions": actions, "marker_collections": len(files),
              "marker_arm": marker_rig.name, "marker_arm_action": baked.name,
              "marker_arm_elbow_rms_rad": float(np.sqrt(np.mean((elbow - q_true) ** 2)))}
    # The real upper-limb recording (third-party test data, when present beside the repo).
    if REAL_C3D.is_file():
        real = mocap_import.import_c3d_markers(bpy.context, str(REAL_C3D), "RESAMPLE", trial="real_upper_limb")
        real_rig, real_action = mocap_import.drive_arm_from_markers(bpy.context, real)
        report.update(real_markers=real.name, real_arm=real_rig.name, real_arm_action=real_action.name)
    # BVH: Blender's exporter writes the demo arm, the Import Mocap BVH path reads it back.
    scene.frame_start, scene.frame_end = 1, int(q_true.size)
    for o in scene.objects:
        o.select_set(o == rig)
    bpy.context.view_layer.objects.active = rig
    bvh = (ctx.out / "data" / "demo_arm.bvh").resolve()
    bpy.ops.export_anim.bvh(filepath=str(bvh), frame_start=1, frame_end=int(q_true.size))
    before = set(bpy.data.objects)
    bpy.ops.synergist.import_mocap(filepath=str(bvh), rate_mode="ADAPT", bvh_z_up=True)
    bvh_rig = next(o for o in bpy.data.objects if o not in before and o.type == "ARMATURE")
    bvh_rig.location.x += 0.6  # beside the demo arm
    report["bvh_rig"] = bvh_rig.name
    # EMG recordings and channel list (the Add EMG Recordings operator).
    _check(bpy.ops.synergist.import_emg(subject=truth["subject"]["id"], **_op_files(files)), "importing the demo EMG")
    report["recordings"] = len(s.recordings)
    report["channels"] = {c.label: c.muscle for c in s.channels if c.include}
    scene.frame_start, scene.frame_end = 1, int(q_true.size)
    ctx.data["rig"] = rig.name
    ctx.report["scene"] = report
    ctx.log(f"scene: {len(files)} trials of markers and EMG, marker arm elbow RMS "
            f"{report['marker_arm_elbow_rms_rad']:.4f} rad, BVH rig {bvh_rig.name}")


def stage_synergies(ctx):
    """Extract synergies through the operator; report N, quality, keys and the fit to the truth."""
    import bpy

    from ..addon.scene import controls
    from ..addon.bridge import fcurves

    ensure_registered()
    s = settings(bpy.context).extract
    s.n_mode, s.n_rule, s.n_max, s.restarts, s.seed = "AUTO", "SLOPE", 5, 5, ctx.seed
    _check(bpy.ops.synergist.extract(), "extracting synergies")
    obj = controls.find_controls(bpy.context)
    summary = controls.get_result(obj)
    truth = ctx.data["truth"]
    W = np.asarray(summary["W"])
    Wu = W / np.linalg.norm(W, axis=0, keepdims=True)
    cos = (Wu.T @ np.asarray(truth["W"])).max(axis=0) if W.shape[1] else []
    keys, errs = [], []
    for action in controls.trial_actions(obj):
        C, rate, f0 = controls.get_dense(action)
        frames = controls.sample_frames(rate, C.shape[1], bpy.context.scene, f0)
        for i in range(C.shape[0]):
            fc = fcurves.find(action, controls.path(controls.synergy_prop(i + 1)), id_data=obj)
            keys.append(len(fc.keyframe_points))
            errs.append(float(np.abs(fcurves.evaluate(fc, frames) - C[i]).max()))
    k = summary["n"] - 1
    ctx.data["controls"] = obj.name
    ctx.report["synergies"] = {
        "controls": obj.name, "n": summary["n"], "rule": summary["rule"], "r2": summary["r2"],
        "vaf": summary["vaf"], "seed": summary["seed"], "restarts": summary["restarts"],
        "trial_actions": len(summary["actions"]), "keys_per_curve_median": float(np.median(keys)),
        "keys_per_curve_max": int(max(keys)), "key_fit_max_error": float(max(errs)),
        "key_tolerance": float(s.key_tolerance), "planted_w_cosine": [float(c) for c in cos]}
    ctx.log(f"synergies: N = {summary['n']} (r2 {summary['r2'][k]:.3f}, VAF {summary['vaf'][k]:.3f}), "
            f"{len(summary['actions'])} trial Actions, median {np.median(keys):.0f} keys per curve, "
            f"max key error {max(errs):.4f}, planted-W cosines {np.round(cos, 3).tolist()}")
