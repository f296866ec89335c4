"""The ``direct`` verb's work (bpy-free): a recording + synergies.json -> re-optimised c_i for
task goals (``sim/direct.py``) and the report with ``goal`` / ``achieved`` / ``errors``.

The arm is the thesis arm described by ``--desc`` (default: the ``arm.json`` that
``motion-synergies`` wrote next to the synergies, else the default arm), or with ``model``
"myoarm" MyoArm's motion build (``workflows.motion_synergies.myoarm_model``, its prescribed
DoF from the synergies' settings) riding on the recorded trunk, from rest in the recording's
first pose (as ``motion-synergies --model myoarm`` made the synergies); the thesis arm starts in the
recording's first pose and rates (the angles of ``analysis.angles``, smoothed as the
synergies' inverse dynamics were: ``settings.inverse_dynamics`` of synergies.json); the
release is the recording's (hand-marker speed peak) unless a frame is given.
"""

import json
from pathlib import Path

import numpy as np

from ..errors import SynergistError
from ..analysis.json_file import read_json


def parse_speed(text):
    """'+10%' -> ('factor', 1.10); '12.5' -> ('m_s', 12.5)."""
    s = str(text).strip()
    try:
        if s.endswith("%"):
            return "factor", 1.0 + float(s[:-1]) / 100.0
        return "m_s", float(s)
    except ValueError:
        raise SynergistError(f"--release-speed {text!r}: give m/s (e.g. 12.5) or a change in percent (e.g. +10%)") from None


def direct_files(input_path, synergies_path, out_path, *, release_speed=None, target=None, release_height=None,
                 release_direction=None, release_frame=None, desc_path=None, model="thesis", trial=None,
                 synergies_out=None, settings=None, progress=None):
    """Run ``sim.direct.direct`` on the throw of ``synergies_path`` (trial ``trial``, default
    the first) for the goals; write the report JSON to ``out_path`` (and, with
    ``synergies_out``, a synergies.json holding the new C). Returns the report dict."""
    from ..sim import direct, inverse
    from ..sim.thesis import model as arm_model
    from .trials import read_arm, rows_for_muscles
    from . import motion_synergies as MS

    if model not in ("thesis", "myoarm"):
        raise SynergistError(f"direct: --model {model!r}: choose thesis or myoarm")
    syn = read_json(synergies_path, "synergies")
    if (syn.get("model") == "myoarm") != (model == "myoarm"):
        raise SynergistError(f"{synergies_path}: synergies of the {syn.get('model', 'thesis')} arm; pass "
                             f"--model {syn.get('model', 'thesis')}")
    try:
        W = np.asarray(syn["W"], dtype=float)
        if model == "thesis":
            W = rows_for_muscles(W, syn["muscles"], synergies_path)
        trials = syn["trials"]
        tr = trials[0] if trial is None else next(t for t in trials if t["name"] == trial)
        C = np.asarray(tr["C"], dtype=float)
        rate = float(tr.get("rate") or 100.0)
    except StopIteration:
        raise SynergistError(f"{synergies_path}: no trial named {trial!r}") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise SynergistError(f"{synergies_path}: not a synergies JSON with muscles, W and trials[C] ({exc})") from None
    cutoff = ((syn.get("settings") or {}).get("inverse_dynamics") or {}).get("cutoff_hz")
    if model == "myoarm":  # the build of motion-synergies --model myoarm (myoarm.json next to the synergies)
        from ..sim.myoarm import simulate as MSim

        kin = (syn.get("settings") or {}).get("prescribed", list(MS.MYOARM_PRESCRIBED))
        marm = MS.myoarm_model(kinematic=kin)
        if list(syn["muscles"]) != list(MSim.info(marm.model).muscle_names):
            raise SynergistError(f"{synergies_path}: its muscles are not those of MyoArm's motion build "
                                 "(make it with motion-synergies --model myoarm)")
        q, base, info = MS.myoarm_motion(input_path, marm.model, rate, cutoff or 10.0)
        if q.shape[0] < C.shape[1]:
            raise SynergistError(f"{input_path}: {q.shape[0]} frames at {rate:g} Hz, the synergies' C has {C.shape[1]}")
        start = inverse.derivatives(q[:C.shape[1]], rate, cutoff)[0][0]
        base = base.head(C.shape[1])
        desc_path = None
    else:
        if desc_path is None and (Path(synergies_path).parent / "arm.json").exists():
            desc_path = Path(synergies_path).parent / "arm.json"
        desc = read_arm(desc_path)
        arm = arm_model.build_model(desc)
        q, info = MS.thesis_motion(input_path, rate)
        if q.shape[0] < C.shape[1]:
            raise SynergistError(f"{input_path}: {q.shape[0]} frames at {rate:g} Hz, the synergies' C has {C.shape[1]}")
        inv = inverse.inverse_dynamics(arm, q[:C.shape[1]], rate, cutoff_hz=cutoff)
    kind = None
    goal_kw = {}
    if release_speed is not None:
        kind, value = parse_speed(release_speed)
        goal_kw["release_speed_factor" if kind == "factor" else "release_speed_m_s"] = value
    if target is not None:
        goal_kw["target_m"] = tuple(float(x) for x in target)
    if release_height is not None:
        goal_kw["release_height_m"] = float(release_height)
    if release_direction is not None:
        goal_kw["release_direction"] = tuple(float(x) for x in release_direction)
    rel = release_frame if release_frame is not None else info.get("release_frame")
    if rel is not None and not 1 <= int(rel) < C.shape[1]:
        raise SynergistError(f"direct: release frame {rel} is outside the throw's {C.shape[1]} frames")
    goals = direct.Goals(release_frame=None if rel is None else int(rel), **goal_kw)
    if model == "myoarm":  # from rest in the recording's first pose, as the synergies were made
        throw = direct.MyoArm(marm, rate, q0=start, qd0=None, base=base)
    else:
        throw = direct.ThesisArm(arm, rate, q0=inv.q[0], qd0=inv.qd[0])
    res = direct.direct(throw, W, C, goals, settings, progress=progress)
    report = res.report()
    report.update(input=str(input_path), synergies=str(synergies_path), arm=str(desc_path or "default"),
                  rate_hz=rate, model=model, C=res.C.tolist(),
                  key_frames=res.key_frames.tolist(), key_values=res.key_values.tolist())
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1))
    if synergies_out:
        new = dict(syn)
        new["trials"] = [dict(t, C=res.C.tolist()) if t is tr else t for t in trials]
        new["direct"] = {k: report[k] for k in ("goal", "achieved", "errors", "release_frame")}
        Path(synergies_out).parent.mkdir(parents=True, exist_ok=True)
        Path(synergies_out).write_text(json.dumps(new))
    return report
