"""From Motion (issue 13 item 1): synergies from joint angles alone, into the controls object.

The job steps (addon/jobs.py):

- :func:`gather` (main thread): the joint-angle targets of the active trial
  (``scene.synergist_sim.motion_source``): the C3D behind the markers (the target Action's
  ``synergist_file`` written by Drive Arm, the active marker collection's, or the only marker
  collection's), read in the worker through ``workflows.motion_synergies.thesis_motion``
  (``analysis.angles``, 200 Hz); or the rig's target Action as hinge angles
  (``armature.target_angles`` on the simulation frames, addon/scene/armature.py's
  convention). The arm description (``simulate.description``: the rig's, or the scene's
  adapted model), the Synergies panel's model order settings, the muscle names of the
  m1..m6 <- EMG map (so the weights carry the same names as EMG-derived ones);
- :func:`compute` (worker, bpy-free): ``adapt_to_motion`` (optional) and
  ``workflows.motion_synergies.from_motion`` (inverse dynamics, static optimisation, NMF,
  tracking, keyframe refinement) on the thesis arm; the result in the format of
  ``addon/scene/extract.compute`` (c_i scaled to 0..1, W's columns scaled inversely;
  ``scale`` records the factors, W / scale has unit columns);
- :func:`apply` (main thread): ``extract.apply`` writes it exactly as Extract does (controls
  object, a trial Action "<trial> [motion] synergies", reduced c_i keys, constant weights,
  backups of a clean earlier Action of the same trial, edited ones never touched); the
  adapted arm becomes the scene's adapted model (the previous one kept in a Text); the report
  (r^2 per DoF of the forward simulation, static optimisation residuals, timings, seed) goes
  into the controls' result (``motion``) and the Text "Synergist From Motion".

MyoArm: not supported (the core's ``from_motion_myoarm`` does not reach the pitches; the CLI
refuses ``--model myoarm`` as well): a one-line error.
"""

import json
import os
from collections import namedtuple

import numpy as np

from ...errors import SynergistError
from ..jobs import as_progress
from ..props import settings

REPORT_TEXT = "Synergist From Motion"
PREVIOUS_MODEL_TEXT = "Synergist adapted model before From Motion"
MARKERS_RATE_HZ = 200.0
CUTOFF_HZ = 10.0

MotionInputs = namedtuple("MotionInputs", "path q rate_hz frame_start desc adapt refine nmf muscles trial file "
                                          "character key_tolerance source W_emg")
MotionInputs.__doc__ = ("path: a C3D (read in the worker) or ''; q (T x 3 rad) the target Action's hinge angles "
                        "at rate_hz (Hz) or None; frame_start the scene frame of sample 0; desc the arm description; "
                        "adapt/refine flags; nmf dict (n, rule, n_max, restarts, seed, threshold); muscles the weight "
                        "names of m1..m6; trial, file name the trial Action; character, key_tolerance as Extract.")


def _trial_name(name):
    for suffix in (" mocap", " arm", " markers"):
        if name.endswith(suffix):
            return name[:-len(suffix)]
    return name


def marker_file(context, target=None):
    """(C3D path, marker collection or None) behind the active trial, or (None, None)."""
    import bpy

    if target is not None and target.get("synergist_file"):
        return str(target["synergist_file"]), bpy.data.collections.get(str(target.get("synergist_markers", "")))
    layer = getattr(context, "view_layer", None) or bpy.context.view_layer
    active = layer.active_layer_collection.collection if layer is not None else None
    if active is not None and active.get("synergist_file"):
        return str(active["synergist_file"]), active
    found = [c for c in bpy.data.collections if c.get("synergist_file")]
    if len(found) == 1:
        return str(found[0]["synergist_file"]), found[0]
    return None, None


def nmf_settings(ex, n_muscles):
    """The Synergies panel's model order settings as the core's arguments."""
    from ..props.enums import NMF_RULE_CODES

    if ex.n_override > 0:
        n = int(ex.n_override)
    elif ex.n_mode == "FIXED":
        n = int(ex.n_fixed)
    else:
        n = "auto"
    rule = NMF_RULE_CODES[ex.n_rule]
    n_max = max(1, min(int(ex.n_max), n_muscles))
    if n == "auto" and rule == "slope" and n_max < 3:
        raise SynergistError(f"From Motion: rule 'slope change' needs Max N >= 3 (got {n_max})")
    if n != "auto" and not 1 <= n <= n_muscles:
        raise SynergistError(f"From Motion: N = {n}: the thesis arm has {n_muscles} muscles")
    return {"n": n, "rule": rule, "n_max": n_max, "restarts": int(ex.restarts), "seed": int(ex.seed),
            "threshold": float(ex.vaf_threshold) if rule == "vaf" else None}


def gather(context):
    """The From Motion inputs (main thread)."""
    from . import armature, simulate as simulate_scene
    from ..props.sim import emg_map
    from ...sim.thesis import description as sim_desc

    scene = context.scene
    cfg = settings(context)
    s = cfg.sim
    if s.model == "myoarm":
        raise SynergistError("From Motion: MyoArm is not supported yet (the core's motion synergies run on the "
                             "thesis arm only); set the Arm model to Thesis arm")
    rig = target = bmap = None
    try:
        rig = simulate_scene.find_rig(scene)
    except SynergistError:
        if s.motion_source == "ACTION":
            raise
    if rig is not None:
        bmap = simulate_scene.bone_map(scene, rig)
        target = simulate_scene.target_action(scene, rig)
    path = coll = None
    if s.motion_source in ("AUTO", "MARKERS"):
        path, coll = marker_file(context, target)
        if path is None and s.motion_source == "MARKERS":
            raise SynergistError("From Motion: no C3D markers for the active trial (import a C3D's markers, or "
                                 "make its marker collection active)")
    q = None
    fps = scene.render.fps / scene.render.fps_base
    if path is not None:
        if not os.path.isfile(path):
            raise SynergistError(f"{path}: no such C3D file (the markers' recording)")
        from .arm_pose import _first_frame

        rate, frame_start = MARKERS_RATE_HZ, _first_frame(coll, scene.frame_start)
        trial = coll.name if coll is not None else os.path.splitext(os.path.basename(path))[0]
        file = os.path.abspath(path)
    else:
        if target is None:
            raise SynergistError(f"scene {scene.name}: no joint-angle targets for From Motion (pick the rig's "
                                 "target Action, or import a C3D's markers)")
        frames = simulate_scene.scene_frames(scene)
        sim_frames, rate = simulate_scene.simulation_frames(scene, frames)
        if sim_frames.size < 10:
            raise SynergistError(f"scene {scene.name}: {sim_frames.size} frames; From Motion needs at least 10")
        q = armature.target_angles(bmap, target, sim_frames)
        frame_start, trial, file = float(sim_frames[0]), target.name, f"action:{target.name}"
    desc = simulate_scene.description(scene, bmap) if bmap is not None else sim_desc.default_description()
    emap = emg_map(s)
    muscles = [emap[m] or m for m in sim_desc.MUSCLES]
    if len(set(muscles)) != len(muscles):
        raise SynergistError(f"From Motion: the muscle map m1..m6 names a muscle twice ({', '.join(muscles)})")
    W_emg = _emg_weights(context, muscles)
    from . import controls

    existing = controls.find_controls(context)  # the scene's controls object, when there is one
    character = existing.synergist.character if existing is not None and existing.synergist.character else \
        (cfg.extract.character or "Character")
    return MotionInputs(path or "", q, float(rate), float(frame_start), desc, bool(s.motion_adapt),
                        bool(s.motion_refine), nmf_settings(cfg.extract, len(muscles)), muscles,
                        _trial_name(trial), file, character,
                        float(cfg.extract.key_tolerance), "markers" if path else "action", W_emg)


def _emg_weights(context, muscles):
    """W (muscles x N) of the controls' EMG extraction when its muscles are these, else None."""
    from . import controls

    obj = controls.find_controls(context)
    summary = controls.get_result(obj) if obj is not None else None
    if not summary or "motion" in summary or "W" not in summary:
        return None
    if [controls.safe_muscle(m) for m in summary.get("muscles", [])] != [controls.safe_muscle(m) for m in muscles]:
        return None
    return np.asarray(summary["W"], dtype=float)


def compute(inp, progress=None):
    """Motion synergies of the inputs (bpy-free); the result in ``extract.compute``'s format
    plus ``motion`` (the report) and ``desc`` (the arm used). Raises errors.Cancelled."""
    from ...workflows import motion_synergies as MS
    from ...sim.thesis import model as sim_model

    progress = as_progress(progress)
    info = {}
    if inp.path:
        progress(0.0, f"joint angles of {os.path.basename(inp.path)}")
        q, info = MS.thesis_motion(inp.path, inp.rate_hz)
    else:
        q = np.asarray(inp.q, dtype=float)
    progress.check()
    desc, adapted = inp.desc, None
    if inp.adapt:
        progress(0.02, "adapting the arm to the motion")
        desc, adapted = MS.adapt_to_motion(desc, q, inp.rate_hz, cutoff_hz=CUTOFF_HZ)
    p = inp.nmf
    res = MS.from_motion(sim_model.build_model(desc), q, inp.rate_hz, n=p["n"], rule=p["rule"], n_max=p["n_max"],
                         restarts=p["restarts"], seed=p["seed"], threshold=p["threshold"], cutoff_hz=CUTOFF_HZ,
                         progress=lambda f, m: progress(0.05 + 0.9 * f, m), trial=inp.trial, condition="motion",
                         refine=inp.refine)
    progress.check()
    W, C = np.asarray(res.W, dtype=float), np.asarray(res.C, dtype=float)
    scale = C.max(axis=1)
    scale = np.where(scale > 0, scale, 1.0)
    motion = res.report()
    motion.update(source=inp.source, input=inp.path or inp.file.replace("action:", "Action "), recording=info, adapted=adapted,
                  muscles_model=list(res.muscles), seed=int(res.seed))
    if inp.W_emg is not None:  # W from motion against W from EMG, cosine per best-matched synergy
        motion["W_vs_emg_cosine"] = [{"motion": i + 1, "emg": j + 1, "cosine": c}
                                     for i, j, c in MS.match_synergies(W, inp.W_emg)]
    progress(1.0, "done")
    return {"muscles": list(inp.muscles), "n": int(res.n), "rule": res.rule, "r2": [float(x) for x in res.r2],
            "vaf": [float(x) for x in res.vaf], "W": W * scale[None, :], "W_unit": W, "scale": scale.tolist(),
            "trials": [{"trial": inp.trial, "condition": "motion", "subject": "", "file": inp.file,
                        "rate_hz": float(inp.rate_hz), "C": C / scale[:, None], "frame_start": inp.frame_start}],
            "seed": int(res.seed), "restarts": int(res.restarts),
            "settings": json.loads(json.dumps(res.settings, default=lambda o: o.tolist() if hasattr(o, "tolist")
                                              else str(o))),
            "warnings": [], "character": inp.character, "key_tolerance": inp.key_tolerance,
            "motion": motion, "desc": desc}


def report_text(result):
    """The Text datablock's lines: r^2 per DoF, residuals, N, timings, then the JSON."""
    m = result["motion"]
    lines = [f"From Motion ({m['source']}: {m['input']}): N = {result['n']} ({result['rule']}), seed {result['seed']}",
             "r2 of the forward simulation against the recording, per DoF:"]
    lines += [f"  {k:9s} {v:.4f}" for k, v in m["r2_sim"].items()]
    lines.append("static optimisation residual torque per DoF (N m): rms, max |.|, rms of the inverse dynamics")
    for k, v in m["static_optimisation_residual_Nm"].items():
        lines.append(f"  {k:9s} {v['rms_Nm']:.4g} {v['max_abs_Nm']:.4g} {v.get('rms_id_Nm', float('nan')):.4g}")
    for m_ in m.get("W_vs_emg_cosine", []):
        lines.append(f"  W from motion {m_['motion']} ~ W from EMG {m_['emg']}: cosine {m_['cosine']:.3f}")
    lines.append("seconds: " + ", ".join(f"{k} {v:.2f}" for k, v in m["seconds"].items()))
    lines.append("")
    lines.append(json.dumps(m, indent=1, default=str))
    return "\n".join(lines)


def apply(context, inp, result):
    """Write the result as Extract does (``extract.apply``), plus the adapted model and the
    report. Returns the controls object."""
    import bpy

    from . import controls, extract

    s = settings(context).sim
    if inp.adapt:
        new = json.dumps(result["desc"])
        if s.adapted_desc and s.adapted_desc != new:  # the previous adapted model is kept
            text = bpy.data.texts.get(PREVIOUS_MODEL_TEXT) or bpy.data.texts.new(PREVIOUS_MODEL_TEXT)
            text.from_string(s.adapted_desc)
        s.adapted_desc = new
    obj = extract.apply(context, result)
    summary = controls.get_result(obj)
    summary["motion"] = result["motion"]
    summary["W_unit"] = np.asarray(result["W_unit"]).tolist()
    controls.set_result(obj, summary)
    text = bpy.data.texts.get(REPORT_TEXT) or bpy.data.texts.new(REPORT_TEXT)
    text.from_string(report_text(result))
    return obj


def from_motion_scene(context, progress=None):
    """Gather, compute and apply synchronously (headless). Returns (controls object, result)."""
    inp = gather(context)
    result = compute(inp, progress)
    return apply(context, inp, result), result


def panel_line(summary):
    """One line for the Synergies panel from the controls' result, or ''."""
    m = (summary or {}).get("motion")
    if not m:
        return ""
    return "From motion: r² " + ", ".join(f"{k} {v:.3f}" for k, v in m["r2_sim"].items())
