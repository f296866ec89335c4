"""The ``direct`` verb's work (bpy-free): a recording + synergies.json -> re-optimised c_i for
task goals (``sim/direct.py``) and the report with ``goal`` / ``achieved`` / ``errors``.

Written once over ``sim.arm.Arm``: the arm the synergies were made on
(``for_synergies``: the thesis arm described by ``--desc``, default the ``arm.json`` that
``motion-synergies`` wrote next to the synergies, else the default arm; MyoArm's motion build,
``sim.myoarm.arm.motion_build``, with the synergies' prescribed DoF, riding on the recorded
trunk), its targets from the recording (``motion``), and the throw's start (``start``: the
recording's first pose, smoothed as the synergies' inverse dynamics were,
``settings.inverse_dynamics`` of synergies.json; the thesis arm with its rates, MyoArm from
rest, as its synergies were made); the release is the recording's (hand-marker speed peak)
unless a frame is given.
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
    from ..sim import arm as Arms
    from ..sim import direct

    try:
        arm_cls = Arms.arm_class(model)
    except SynergistError:
        raise SynergistError(f"direct: --model {model!r}: choose {' or '.join(Arms.KINDS)}") from None
    syn = read_json(synergies_path, "synergies")
    made_on = syn.get("model", Arms.DEFAULT_KIND)
    if made_on != model:
        raise SynergistError(f"{synergies_path}: synergies of the {made_on} arm; pass --model {made_on}")
    try:
        W = np.asarray(syn["W"], dtype=float)
        names = list(syn["muscles"])
        trials = syn["trials"]
        tr = trials[0] if trial is None else next(t for t in trials if t["name"] == trial)
        C = np.asarray(tr["C"], dtype=float)
        from ..analysis import bounded_input as B

        rate = B.number(tr.get("rate") or 100.0, f"{synergies_path}: trial rate", kind="rate_hz")  # not coerced
    except StopIteration:
        raise SynergistError(f"{synergies_path}: no trial named {trial!r}") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise SynergistError(f"{synergies_path}: not a synergies JSON with muscles, W and trials[C] ({exc})") from None
    cutoff = ((syn.get("settings") or {}).get("inverse_dynamics") or {}).get("cutoff_hz")
    # the arm the synergies were made on (thesis: --desc or arm.json beside them; MyoArm: the motion build
    # with the synergies' prescribed DoF), its targets from the recording, and the throw's start
    arm, desc_path = arm_cls.for_synergies(syn, synergies_path, desc_path)
    W = arm.rows(W, names, synergies_path)
    q, base, info = arm.motion(input_path, rate, cutoff)
    if q.shape[0] < C.shape[1]:
        raise SynergistError(f"{input_path}: {q.shape[0]} frames at {rate:g} Hz, the synergies' C has {C.shape[1]}")
    q0, qd0 = arm.start(q[:C.shape[1]], rate, cutoff)
    base = None if base is None else base.head(C.shape[1])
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
    throw = direct.Throw(arm, rate, q0=q0, qd0=qd0, base=base)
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
