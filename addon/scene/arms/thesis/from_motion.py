"""From Motion on the thesis arm (addon/scene/from_motion.py looks this room up): its joint-angle
targets, the motion synergies of its three hinges, and the adapted arm it leaves behind.

- :func:`gather` (main thread): the C3D behind the markers (``from_motion.sources``), read in
  the worker through ``workflows.motion_synergies.thesis_motion`` (``analysis.angles``,
  :data:`MARKERS_RATE_HZ`), or the rig's target Action as hinge angles (``armature.target_angles``
  on the simulation frames); the arm description (the rig's, or the scene's adapted model), the
  muscle names of the m1..m6 <- EMG map (the weights carry the same names as EMG-derived ones);
- :func:`compute` (bpy-free): ``adapt_to_motion`` (the Adapt arm toggle) and
  ``workflows.motion_synergies.from_motion`` (inverse dynamics, static optimisation, NMF,
  tracking, keyframe refinement);
- :func:`apply` (main thread): the adapted arm becomes the scene's adapted model (the previous
  one kept in a Text).
"""

import json
import os
from types import SimpleNamespace

import numpy as np

from .....errors import SynergistError

MARKERS_RATE_HZ = 200.0
PREVIOUS_MODEL_TEXT = "Synergist adapted model before From Motion"

ThesisMotion = SimpleNamespace  # path ('' or a C3D read in the worker), q (T x 3 rad or None), desc, adapt,
#                                 key_tolerance (the c_i keys' reduction, as the controls will hold them)


def gather(context, src):
    """The thesis arm's :class:`from_motion.ArmMotion` of the sources ``src`` (main thread)."""
    from . import simulate as thesis_sim
    from ... import armature, simulate as simulate_scene
    from . import KIND
    from ...from_motion import ArmMotion, trial_name
    from ....props import settings
    from ....props.sim import emg_map
    from .....sim.thesis import description as sim_desc

    scene = context.scene
    s = settings(context).sim
    if src.path is None and s.motion_source == "MARKERS":
        raise SynergistError("From Motion: no C3D markers for the active trial (import a C3D's markers, or "
                             "make its marker collection active)")
    bmap = simulate_scene.bone_map(scene, src.rig) if src.rig is not None else None
    q = None
    if src.path:
        if not os.path.isfile(src.path):
            raise SynergistError(f"{src.path}: no such C3D file (the markers' recording)")
        from ...mocap import first_frame as _first_frame

        rate, frame_start = MARKERS_RATE_HZ, _first_frame(src.coll, scene.frame_start)
        trial = src.coll.name if src.coll is not None else os.path.splitext(os.path.basename(src.path))[0]
        file, source = os.path.abspath(src.path), "markers"
    else:
        if src.target is None:
            raise SynergistError(f"scene {scene.name}: no joint-angle targets for From Motion (pick the rig's "
                                 "target Action, or import a C3D's markers)")
        sim_frames, rate = thesis_sim.simulation_frames(scene, simulate_scene.scene_frames(scene))
        if sim_frames.size < 10:
            raise SynergistError(f"scene {scene.name}: {sim_frames.size} frames; From Motion needs at least 10")
        q = armature.target_angles(bmap, src.target, sim_frames)
        frame_start, trial, file, source = float(sim_frames[0]), src.target.name, f"action:{src.target.name}", "action"
    desc = thesis_sim.description(scene, bmap) if bmap is not None else sim_desc.default_description()
    emap = emg_map(s)
    off = [m for m in sim_desc.MUSCLES if emap[m] is None]
    if off:  # Simulate gives a none muscle no drive: synergies fitted with it would not be the ones simulated
        raise SynergistError(f"From Motion: {', '.join(off)} mapped to none; From Motion fits all six muscles "
                             f"from the motion: name {'them' if len(off) > 1 else 'it'} in the muscle map "
                             f"(e.g. {off[0]} <- {sim_desc.MUSCLE_EMG[off[0]]})")
    muscles = [emap[m] for m in sim_desc.MUSCLES]
    if len(set(muscles)) != len(muscles):
        raise SynergistError(f"From Motion: the muscle map m1..m6 names a muscle twice ({', '.join(muscles)})")
    return ArmMotion(KIND, source, trial_name(trial), file, float(rate), float(frame_start), muscles,
                     ThesisMotion(path=src.path or "", q=q, desc=desc, adapt=bool(s.motion_adapt),
                                  key_tolerance=float(settings(context).extract.key_tolerance)))


def compute(motion, nmf, refine, threads, progress):
    """(``MotionSynergies``, report extras, result extras) of the thesis arm (bpy-free);
    ``progress`` a jobs.Progress (raises errors.Cancelled)."""
    from ...from_motion import CUTOFF_HZ
    from .....workflows import motion_synergies as MS
    from .....sim.thesis import model as sim_model

    d = motion.data
    info = {}
    if d.path:
        progress(0.0, f"joint angles of {os.path.basename(d.path)}")
        q, info = MS.thesis_motion(d.path, motion.rate_hz)
    else:
        q = np.asarray(d.q, dtype=float)
    progress.check()
    desc, adapted = d.desc, None
    if d.adapt:
        progress(0.02, "adapting the arm to the motion")
        desc, adapted = MS.adapt_to_motion(desc, q, motion.rate_hz, cutoff_hz=CUTOFF_HZ)
    model = sim_model.build_model(desc)
    res = MS.from_motion(model, q, motion.rate_hz, cutoff_hz=CUTOFF_HZ,
                         progress=lambda f, m: progress(0.05 + 0.9 * f, m), trial=motion.trial, condition="motion",
                         refine=refine, **nmf)
    extras = {"recording": info, "adapted": adapted}
    extras.update(start_and_score(res, q, motion, model))
    if d.path:
        extras["input"] = d.path  # the recording as the markers name it
    return res, extras, {"desc": desc}


def start_and_score(res, q, motion, model):
    """What Simulate replays (issue 18: one score): the initial state the forward simulation started
    from (the low-passed first frame and rates, rad and rad/s, at scene frame ``frame``), and the r^2
    of the c_i as the controls will hold them (each reduced to keys within the key tolerance, as
    ``controls.reduce_coefficients`` does) against the targets themselves (``r2_sim``: what
    Simulate scores; the dense C's stays as ``r2_sim_dense``, against the low-passed targets as
    ``r2_sim_lowpass``)."""
    from ...from_motion import CUTOFF_HZ
    from .....sim import inverse, keys
    from .....sim.thesis import simulate as sim
    from .....workflows import motion_synergies as MS

    q_lp, qd_lp, _ = inverse.derivatives(q, motion.rate_hz, CUTOFF_HZ)
    C = np.asarray(res.C, dtype=float)
    scale = C.max(axis=1)
    scale = np.where(scale > 0, scale, 1.0)
    t = np.arange(C.shape[1], dtype=float)
    C_keys = np.empty_like(C)
    for i, c in enumerate(np.clip(C / scale[:, None], 0.0, 1.0)):
        idx = keys.reduce_keys(t, c, motion.data.key_tolerance)
        C_keys[i] = keys.curve_from_keys(t[idx], c[idx], t) * scale[i]
    q_keys = MS.thesis_forward(model, q_lp[0], qd_lp[0], motion.rate_hz)(res.W, C_keys)
    return {"initial_state": {"q0_rad": [float(x) for x in q_lp[0]], "qd0_rad_s": [float(x) for x in qd_lp[0]],
                              "frame": float(motion.frame_start), "rate_hz": float(motion.rate_hz),
                              "input": motion.file},
            "r2_sim": {k: float(v) for k, v in sim.r2(np.asarray(q_keys), q).items()},
            "r2_sim_dense": {k: float(v) for k, v in sim.r2(np.asarray(res.q_sim), q).items()},
            "r2_sim_lowpass": dict(res.r2_sim)}


def apply(context, motion, result):
    """The adapted arm (when Adapt arm is on) becomes the scene's adapted model; the previous
    one is kept in the Text :data:`PREVIOUS_MODEL_TEXT` (main thread)."""
    import bpy

    from ....props import settings

    if not motion.data.adapt:
        return
    s = settings(context).sim
    new = json.dumps(result["desc"])
    if s.adapted_desc and s.adapted_desc != new:
        text = bpy.data.texts.get(PREVIOUS_MODEL_TEXT) or bpy.data.texts.new(PREVIOUS_MODEL_TEXT)
        text.from_string(s.adapted_desc)
    s.adapted_desc = new
