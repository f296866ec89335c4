"""From Motion (issue 13 item 1): synergies from joint angles alone, into the controls object.

The job steps (addon/jobs.py), on the Simulation panel's arm (``arms.arm_room``: the room's
``from_motion`` module gathers its targets and runs its core; no branch on the arm here):

- :func:`gather` (main thread): the sources of the active trial (:func:`sources`:
  ``scene.synergist_sim.motion_source``: Auto, the rig's target Action when there is one, so that
  From Motion fits what Simulate bakes and judges (the same target, initial pose, arm and C:
  Simulate's r^2 is From Motion's), else the markers; Markers: the C3D behind the markers, i.e.
  the target Action's ``synergist_file`` written by Drive Arm, the active marker collection's or
  the only marker collection's; Action: the rig's target Action), the arm's joint-angle targets from them
  (addon/scene/arms/thesis/from_motion.py: the markers' or the Action's three hinge angles;
  addon/scene/arms/myoarm/from_motion.py: the Action's arm poses as ISB angles, MyoArm's seven
  coordinates in the worker), the Synergies panel's model order settings, and the controls'
  EMG weights when their muscles are the arm's (to compare);
- :func:`compute` (worker, bpy-free): the arm's motion synergies (``workflows.motion_synergies``:
  ``from_motion`` on the thesis arm, ``from_motion_myoarm`` on MyoArm); the result in the
  format of ``addon/scene/extract.compute`` (c_i scaled to 0..1, W's columns scaled inversely;
  ``scale`` records the factors, W / scale has unit columns);
- :func:`apply` (main thread): ``extract.apply`` writes it exactly as Extract does (controls
  object, a trial Action "<trial> [motion] synergies", reduced c_i keys, constant weights,
  backups of a clean earlier Action of the same trial, edited ones never touched); the arm's
  room applies what is its own (the thesis arm: the adapted arm becomes the scene's adapted
  model, the previous one kept in a Text); the report (r^2 per DoF of the forward simulation,
  static optimisation residuals, timings, seed) goes into the controls' result (``motion``) and
  the Text "Synergist From Motion".

A failed or cancelled compute changes nothing: only :func:`apply` writes.
"""

import json
from collections import namedtuple

import numpy as np

from ...errors import SynergistError
from ..jobs import as_progress
from ..props import settings

REPORT_TEXT = "Synergist From Motion"
CUTOFF_HZ = 10.0

Sources = namedtuple("Sources", "rig target path coll")
Sources.__doc__ = "The scene's rig and target Action (or None), the C3D path and marker collection (or None)."
ArmMotion = namedtuple("ArmMotion", "kind source trial file rate_hz frame_start muscles data")
ArmMotion.__doc__ = ("An arm room's targets: kind (the arm), source ('markers' / 'action'), trial and file name the "
                     "trial Action; rate_hz (Hz) and frame_start (the scene frame of sample 0); muscles the weight "
                     "names (None: the model's, known in the worker); data the room's own plain inputs.")
MotionInputs = namedtuple("MotionInputs", "motion nmf refine threads character key_tolerance W_emg")
MotionInputs.__doc__ = ("motion: ArmMotion; nmf dict (n, rule, n_max, restarts, seed, threshold); refine flag; "
                        "threads of the rollouts; character, key_tolerance as Extract; W_emg the controls' EMG "
                        "weights or None.")


def room(of):
    """``from_motion`` of addon/scene/arms/<arm>/ for the arm of ``of`` (``arms.stages.stage``)."""
    from .arms.stages import stage

    return stage(of, "from_motion")


def trial_name(name):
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


def sources(context):
    """The :data:`Sources` of the active trial for the Motion setting (main thread); the arm's
    room says what it cannot read."""
    from . import simulate as simulate_scene

    scene = context.scene
    s = settings(context).sim
    rig = target = None
    try:
        rig = simulate_scene.find_rig(scene)
    except SynergistError:
        if s.motion_source == "ACTION":
            raise
    if rig is not None:
        target = simulate_scene.target_action(scene, rig)
    # Auto: the rig's target Action when there is one (what Simulate bakes and judges: one target, one
    # score), else the markers; Markers: the C3D even beside a rig's Action
    markers = s.motion_source == "MARKERS" or (s.motion_source == "AUTO" and target is None)
    path, coll = marker_file(context, target) if markers else (None, None)
    return Sources(rig, target, path, coll)


def nmf_settings(ex, n_muscles=None):
    """The Synergies panel's model order settings as the core's arguments (``n_muscles``: the
    arm's muscles, None when known in the worker only: the core checks N there)."""
    from ..props.enums import NMF_RULE_CODES

    if ex.n_override > 0:
        n = int(ex.n_override)
    elif ex.n_mode == "FIXED":
        n = int(ex.n_fixed)
    else:
        n = "auto"
    rule = NMF_RULE_CODES[ex.n_rule]
    n_max = max(1, int(ex.n_max) if n_muscles is None else min(int(ex.n_max), n_muscles))
    if n == "auto" and rule == "slope" and n_max < 3:
        raise SynergistError(f"From Motion: rule 'slope change' needs Max N >= 3 (got {n_max})")
    if n != "auto" and n_muscles is not None and not 1 <= n <= n_muscles:
        raise SynergistError(f"From Motion: N = {n}: the arm has {n_muscles} muscles")
    return {"n": n, "rule": rule, "n_max": n_max, "restarts": int(ex.restarts), "seed": int(ex.seed),
            "threshold": float(ex.vaf_threshold) if rule == "vaf" else None}


def gather(context):
    """The From Motion inputs (main thread)."""
    from . import controls
    from ..props import preferences

    cfg = settings(context)
    s = cfg.sim
    motion = room(context.scene).gather(context, sources(context))
    n_muscles = len(motion.muscles) if motion.muscles is not None else None
    W_emg = _emg_weights(context, motion.muscles) if motion.muscles is not None else None
    existing = controls.find_controls(context)  # the scene's controls object, when there is one
    character = existing.synergist.character if existing is not None and existing.synergist.character else \
        (cfg.extract.character or "Character")
    return MotionInputs(motion, nmf_settings(cfg.extract, n_muscles), bool(s.motion_refine),
                        preferences.worker_threads(), character, float(cfg.extract.key_tolerance), W_emg)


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
    """Motion synergies of the inputs on their arm (bpy-free); the result in
    ``extract.compute``'s format plus ``motion`` (the report) and the room's own entries (the
    thesis arm: ``desc``, the arm used). Raises errors.Cancelled."""
    from ...workflows import motion_synergies as MS

    progress = as_progress(progress)
    m = inp.motion
    res, extras, own = room(m.kind).compute(m, inp.nmf, inp.refine, inp.threads, progress)
    progress.check()
    W, C = np.asarray(res.W, dtype=float), np.asarray(res.C, dtype=float)
    scale = C.max(axis=1)
    scale = np.where(scale > 0, scale, 1.0)
    motion = res.report()
    motion.update(source=m.source, input=m.file.replace("action:", "Action "), model=m.kind,
                  muscles_model=list(res.muscles), seed=int(res.seed))
    motion.update(extras)  # the room's: recording, adapted, input
    if inp.W_emg is not None:  # W from motion against W from EMG, cosine per best-matched synergy
        motion["W_vs_emg_cosine"] = [{"motion": i + 1, "emg": j + 1, "cosine": c}
                                     for i, j, c in MS.match_synergies(W, inp.W_emg)]
    progress(1.0, "done")
    out = {"muscles": list(m.muscles if m.muscles is not None else res.muscles), "n": int(res.n), "rule": res.rule,
           "r2": [float(x) for x in res.r2], "vaf": [float(x) for x in res.vaf], "W": W * scale[None, :],
           "W_unit": W, "scale": scale.tolist(),
           "trials": [{"trial": m.trial, "condition": "motion", "subject": "", "file": m.file,
                       "rate_hz": float(m.rate_hz), "C": C / scale[:, None], "frame_start": m.frame_start}],
           "seed": int(res.seed), "restarts": int(res.restarts),
           "settings": json.loads(json.dumps(res.settings, default=lambda o: o.tolist() if hasattr(o, "tolist")
                                             else str(o))),
           "warnings": [], "character": inp.character, "key_tolerance": inp.key_tolerance, "motion": motion}
    out.update(own)
    return out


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
    """Write the result as Extract does (``extract.apply``), plus what the arm's room applies
    (the thesis arm: the adapted model) and the report. Returns the controls object."""
    import bpy

    from . import controls, extract

    room(inp.motion.kind).apply(context, inp.motion, result)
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
