"""Synergy extraction from the scene's recordings into the controls object (headless).

Three steps, so that operators can run the slow middle one in a worker thread:

1. :func:`build_spec` (main thread) reads ``scene.synergist`` (recordings, channel map, EMG
   and NMF settings) into a plain dict;
2. :func:`compute` (any thread, no bpy) loads the files (``analysis.recordings``) and runs
   ``analysis.pipeline.extract`` (EMG chain + NMF sweep); returns a plain result dict;
3. :func:`apply` (main thread) writes the result: the controls object, one Action per trial
   with synergy_<i> keys reduced from the dense C, constant weight_<m>_<i> curves, the
   activation view, the r^2 / VAF and W pictures.

Scaling: the core returns W with unit-L2 columns. The curves need c_i in 0..1, so each c_i is
divided by its peak over all trials and W's column i multiplied by it (A = W C unchanged);
``result["scale"]`` records the factors.

Re-running an extraction never overwrites edited curves: an existing trial Action of the same
trial is reused only when its synergy and weight curves are still exactly those Synergist
wrote (:func:`controls.is_edited`: keys, handles, handle types, interpolation, easing,
extrapolation, modifiers, keys added or deleted), and its curves are stashed as a backup
Action first (``backups.stash``); otherwise a new Action is made (Blender appends .001).
"""

import json
import os

import numpy as np

from ...errors import SynergistError
from ..jobs import as_progress
from ..props.enums import NMF_RULE_CODES
from ..props import settings



def build_spec(context):
    """The extraction inputs from the scene's settings, as plain data (no bpy objects)."""
    s = settings(context).extract
    files = [{"path": bpy_abspath(r.filepath), "trial": r.trial, "condition": r.condition,
              "subject": r.subject or "S01"} for r in s.recordings if r.include]
    if not files:
        raise SynergistError("extraction: no recording is included (add files in the EMG panel)")
    channels = {}
    for ch in s.channels:
        if ch.include:
            if not ch.muscle.strip():
                raise SynergistError(f"channel {ch.label!r}: included but has no muscle name")
            channels[ch.label] = ch.muscle.strip()
    if not channels:
        raise SynergistError("extraction: no EMG channel is included")
    muscles = list(channels.values())
    dup = {m for m in muscles if muscles.count(m) > 1}
    if dup:
        raise SynergistError(f"extraction: muscle {sorted(dup)[0]} is given to two channels")
    fps = context.scene.render.fps / context.scene.render.fps_base
    return {
        "files": files, "channels": channels, "scene_fps": fps,
        "emg": {"bandpass_hz": [s.bandpass_low_hz, s.bandpass_high_hz], "lowpass_hz": s.lowpass_hz,
                "bandpass_order": s.bandpass_order, "lowpass_order": s.lowpass_order,
                "normalise": s.normalise},
        "nmf": {"n_mode": s.n_mode, "rule": NMF_RULE_CODES[s.n_rule], "vaf_threshold": s.vaf_threshold,
                "n_fixed": s.n_fixed, "n_max": s.n_max, "restarts": s.restarts, "seed": s.seed,
                "n_override": s.n_override},
        "character": s.character or "Character", "key_tolerance": s.key_tolerance,
    }


def bpy_abspath(p):
    import bpy

    return os.path.abspath(bpy.path.abspath(p))


def _load_trial(f, spec):
    """One recordings.Trial with the spec's channels, named by the user's muscle names."""
    from ...analysis import recordings

    rec = recordings.load(f["path"])
    present = {lab.strip() for lab in rec.analog_labels}
    missing = [lab for lab in spec["channels"] if lab not in present]
    if missing:
        raise SynergistError(f"{f['path']}: channel {missing[0]!r} is missing in this file")
    tr = recordings.make_trial(rec, f["condition"], channels=list(spec["channels"]),
                               subject=f["subject"], name=f["trial"])
    if tr.excluded:
        raise SynergistError(f"{f['path']}: channel {tr.excluded[0][0]!r} is {tr.excluded[0][1]} "
                             "(untick it in the channel list)")
    tr.muscles = [spec["channels"][lab.strip()] for lab in tr.labels]
    return tr, rec.point_rate


def emg_settings(spec, rate_hz):
    """The core's EMG chain settings from the panel's (rates in Hz)."""
    from ...analysis import emg

    e = spec["emg"]
    return emg.Settings(bandpass_hz=tuple(e["bandpass_hz"]), bandpass_order=int(e["bandpass_order"]),
                        lowpass_hz=float(e["lowpass_hz"]), lowpass_order=int(e["lowpass_order"]),
                        rate_hz=float(rate_hz), normalise="peak" if e["normalise"] == "SUBJECT" else None)


def compute(spec, progress=None):
    """Run the core's EMG chain and NMF sweep on the spec's files (no bpy). Returns a dict;
    raises errors.Cancelled when ``progress`` (a jobs.Progress) is cancelled."""
    from ...analysis import pipeline

    progress = as_progress(progress)

    trials, rates = [], []
    n_files = len(spec["files"])
    for k, f in enumerate(spec["files"]):
        progress(0.4 * k / n_files, f"loading {os.path.basename(f['path'])}")
        tr, point_rate = _load_trial(f, spec)
        trials.append(tr)
        rates.append(point_rate)
    rate = next((r for r in rates if r), spec["scene_fps"])  # envelopes at the mocap rate
    p = spec["nmf"]
    D = len(trials[0].muscles)
    fixed = p["n_override"] if p["n_override"] > 0 else (p["n_fixed"] if p["n_mode"] == "FIXED" else None)
    n_max = max(1, min(int(p["n_max"]), D))
    if fixed is None and p["rule"] == "slope" and n_max < 3:
        raise SynergistError(f"rule 'slope change' needs Max N >= 3 (got {n_max}, {D} muscles)")
    progress(0.4, f"EMG chain and NMF, N = 1..{max(n_max, fixed or 0)}")
    ex = pipeline.extract(trials, emg_settings(spec, rate), n="auto" if fixed is None else int(fixed),
                          rule=p["rule"], n_max=n_max, restarts=int(p["restarts"]), seed=int(p["seed"]),
                          threshold=p["vaf_threshold"] if p["rule"] == "vaf" else None,
                          progress=lambda k, total: progress(0.4 + 0.55 * k / total,
                                                             f"NMF: N = {k} of {total} done"))
    progress.check()
    W = np.asarray(ex.W)
    C = np.concatenate([t.C for t in ex.trials], axis=1)
    scale = C.max(axis=1)
    scale = np.where(scale > 0, scale, 1.0)
    Wc = W * scale[None, :]
    out_trials = [{"trial": t.name, "condition": t.condition, "subject": t.subject, "file": f["path"],
                   "rate_hz": float(t.rate), "C": np.asarray(t.C) / scale[:, None]}
                  for t, f in zip(ex.trials, spec["files"])]
    progress(1.0, "done")
    return {"muscles": list(ex.muscles), "n": int(ex.n), "rule": ex.rule, "r2": [float(x) for x in ex.r2],
            "vaf": [float(x) for x in ex.vaf], "W": Wc, "W_unit": W, "scale": scale.tolist(),
            "C_core": C, "trials": out_trials, "seed": int(ex.seed), "restarts": int(ex.restarts),
            "settings": {"emg": spec["emg"], "nmf": spec["nmf"], "applied": _plain(ex.settings)},
            "warnings": list(ex.warnings), "character": spec["character"],
            "key_tolerance": spec["key_tolerance"]}


def _plain(x):
    """JSON-able copy of nested settings (tuples -> lists, numpy scalars -> floats)."""
    return json.loads(json.dumps(x, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))


def _existing_actions(controls_obj, trial, file):
    """(the trial's Action still exactly as Synergist wrote it, or None; the names of the
    trial's Actions the user edited). See :func:`controls.is_edited` for what counts."""
    from . import controls

    clean, edited = None, []
    for action in controls.trial_actions():
        info = action.get(controls.TRIAL_KEY)
        if info and info.get("trial") == trial and info.get("file") == file and \
                controls.HASH_KEY in action.keys():
            if controls.is_edited(controls_obj, action):
                edited.append(action.name)
            elif clean is None:
                clean = action
    return clean, edited


def _clear_synergist_curves(controls_obj, action):
    from ..bridge import fcurves

    for fc in list(fcurves.all_fcurves(action, controls_obj)):
        if fc.data_path.startswith(('["synergy_', '["weight_', '["activation_')):
            fcurves.remove(action, fc, controls_obj)


def apply(context, result):
    """Write an extraction result into the scene; returns the controls object."""
    from . import backups, controls
    from ..bridge import fcurves, previews

    scene = context.scene
    muscles, n, W = result["muscles"], result["n"], np.asarray(result["W"])
    obj = controls.ensure_controls(context, result["character"], muscles, n, W)
    names = controls.muscles_of(obj)
    actions, kept = [], []
    for tr in result["trials"]:
        action, edited = _existing_actions(obj, tr["trial"], tr["file"])
        kept.extend(edited)  # the user's curves: never touched
        if action is not None:
            backups.stash(action, "Re-extract", obj.id_type, context=context)
            _clear_synergist_curves(obj, action)
        else:
            action = controls.trial_action(obj, tr["trial"], tr["condition"], tr["subject"], tr["file"])
        controls.set_dense(action, tr["C"], tr["rate_hz"], frame_start=float(tr.get("frame_start", 1.0)))
        fcurves.assign(obj, action)
        controls.reduce_coefficients(obj, action, result["key_tolerance"])
        for j, m in enumerate(names):
            for i in range(1, n + 1):
                controls.set_weight_keys(obj, action, m, i, [1.0], [W[j, i - 1]])
        controls.mark_written(obj, action)
        controls.bake_activation_view(obj, action, force=True)
        actions.append(action)
    fcurves.assign(obj, actions[0])
    frames = controls.action_frames(actions[0])
    scene.frame_start, scene.frame_end = int(frames[0]), int(frames[-1])
    summary = {"muscles": names, "n": n, "rule": result["rule"], "r2": result["r2"], "vaf": result["vaf"],
               "W": W.tolist(), "scale": result["scale"], "seed": result["seed"],
               "restarts": result["restarts"], "settings": result["settings"],
               "recordings": [{k: tr[k] for k in ("trial", "condition", "subject", "file")}
                              for tr in result["trials"]],
               "actions": [a.name for a in actions], "kept_edited": kept}
    controls.set_result(obj, summary)
    obj.synergist.recordings = json.dumps(summary["recordings"])
    obj.synergist.rate_hz = float(result["trials"][0]["rate_hz"])
    previews.update_pictures(summary)
    return obj


def extract_to_controls(context, progress=None):
    """Headless extraction from the scene's settings: build_spec, compute, apply."""
    result = compute(build_spec(context), progress)
    return apply(context, result)
