"""From Motion on MyoArm (addon/scene/from_motion.py looks this room up): synergies of the rig's
target Action on the very MyoArm that Simulate bakes, so that Simulate replays them.

- :func:`gather` (main thread): the rig's driven bones and rest pose (``arm_pose``), the
  simulation frames of MyoArm's Simulate, the target Action's arm pose at each of them as ISB
  angles relative to the chest bone and the rig's rest pose (``optimise.target_angles``, as
  MyoArm's Optimise gathers its targets), the chest bone's world pose (the trunk) and the
  scene's adapted muscle-group scalings. The weights are named after MyoArm's own muscles
  (known once the model is built, in the worker; Simulate's muscle map then drives each muscle
  by its own row). C3D markers are not read here: Drive Arm bakes them onto the rig first.
- :func:`compute` (bpy-free): the ISB angles as MyoArm's seven coordinates
  (``sim.myoarm.targets.coordinates``, the shoulder solved from the humerus-thorax rotation),
  the trunk (``simulate.trunk``), and ``workflows.motion_synergies.from_motion_myoarm`` on
  Simulate's model (``simulate.arm``) with all seven DoF muscle-driven and the forward
  simulation and the refinement started where Simulate starts (MyoArm's reference pose, at
  rest), so that Simulate replays what the report says (a 7-DoF open-loop throw is sensitive to
  its start). The keyframe refinement weighs the CLI's DoF
  (``workflows.motion_synergies.MYOARM_REFINE_WEIGHTS``) that move by at least
  :data:`MIN_RANGE_DEG` in the clip (the r^2 of a still DoF measures noise).
- :func:`apply`: nothing beyond what Extract writes.

Simulate starts MyoArm at its reference pose (arm hanging, at rest): a clip that starts far from
it is matched from there (the report's r^2 says how well).
"""

from types import SimpleNamespace

import numpy as np

from ... import arm_pose, armature
from . import optimise as myoarm_opt, simulate as simulate_myoarm
from .....errors import SynergistError

MIN_RANGE_DEG = 5.0  # a DoF moving less than this in the clip is not weighed by the refinement


def gather(context, src):
    """MyoArm's :class:`from_motion.ArmMotion` of the rig's target Action (main thread)."""
    from ... import simulate as simulate_scene
    from . import KIND
    from ...from_motion import ArmMotion, trial_name
    from ....props import settings
    from ....props.sim import bone_names

    scene = context.scene
    s = settings(context).sim
    if s.motion_source == "MARKERS":
        raise SynergistError("From Motion on MyoArm reads the rig's target Action (Drive Arm bakes the markers "
                             "onto it); set Motion to Target Action")
    if src.rig is None or src.target is None:
        raise SynergistError(f"scene {scene.name}: no target Action for From Motion on MyoArm (pick the rig's "
                             "target Action in the Simulation panel)")
    rig, target = src.rig, src.target
    ab = armature.detect_arm(rig, bone_names(s))
    rest = arm_pose.rest_arm(rig, ab)
    sim_frames, rate = simulate_myoarm.simulation_frames(scene, simulate_scene.scene_frames(scene))
    if sim_frames.size < 10:
        raise SynergistError(f"scene {scene.name}: {sim_frames.size} frames; From Motion needs at least 10")
    angles = myoarm_opt.target_angles(context, rig, SimpleNamespace(bones=ab, rest=rest), target, sim_frames)
    bad = ~np.all(np.isfinite(np.column_stack(list(angles.values()))), axis=1)
    if bad.any():
        raise SynergistError(f"Action {target.name}: the arm's angles are undefined at {int(bad.sum())} of the "
                             f"{bad.size} simulated frames")
    if arm_pose.moves(rig, ab.chest):
        chest, _ = arm_pose.evaluated_matrices(context, rig, ab.chest, sim_frames)
    else:
        chest = np.repeat(arm_pose.evaluated_matrices(context, rig, ab.chest, sim_frames[:1])[0], sim_frames.size,
                          axis=0)
    data = SimpleNamespace(angles=angles, rest=rest, chest=chest, scalings=s.myoarm_scalings)
    return ArmMotion(KIND, "action", trial_name(target.name), f"action:{target.name}", float(rate),
                     float(sim_frames[0]), None, data)


# the key refinement's starts (workflows.motion_synergies.REFINE_START_NOISE): an animator's clip is short, so
# two more first rounds cost seconds, and they turn a chaotic refinement's frequent miss (the test clip's elbow
# at r^2 0.43-0.83 for three perturbations of its angles in six) into a fit (0.93-1.0 over twelve, ten >= 0.98);
# the CLI's pitches gained nothing from them (same throw, 70 s instead of 38 s) and keep one start
REFINE_STARTS = 3


def refine_weights(q):
    """The refinement's DoF weights for the target ``q`` (T x 7 rad): the CLI's, zero on a DoF
    that moves less than :data:`MIN_RANGE_DEG`."""
    from .....sim.myoarm import spec as Sp
    from .....workflows.motion_synergies import MYOARM_REFINE_WEIGHTS

    span = np.degrees(np.ptp(q, axis=0))
    return {d: (w if span[Sp.DOFS.index(d)] >= MIN_RANGE_DEG else 0.0) for d, w in MYOARM_REFINE_WEIGHTS.items()}


def compute(motion, nmf, refine, threads, progress):
    """(``MotionSynergies``, report extras, result extras) on Simulate's MyoArm (bpy-free);
    ``progress`` a jobs.Progress (raises errors.Cancelled)."""
    from ...from_motion import CUTOFF_HZ
    from .....sim.myoarm import targets as Tg
    from .....workflows import motion_synergies as MS

    d = motion.data
    progress(0.0, "MyoArm: building the model")
    a = simulate_myoarm.arm(d.scalings)
    q, notes = Tg.coordinates(a.model, d.angles)
    base = simulate_myoarm.trunk(a.model, d.rest, d.chest, motion.rate_hz)
    progress.check()
    weights = refine_weights(q)
    res = MS.from_motion_myoarm(a.model, q, motion.rate_hz, base=base, cutoff_hz=CUTOFF_HZ, trial=motion.trial,
                                condition="motion", refine=refine, refine_weights=weights, threads=threads,
                                q0=np.zeros(q.shape[1]), progress=lambda f, m: progress(0.02 + 0.93 * f, m),
                                refine_starts=REFINE_STARTS, **nmf)
    extras = {"recording": {"notes": notes, "model": a.summary(), "refine_weights": weights}, "adapted": None}
    return res, extras, {}


def apply(context, motion, result):
    """Nothing beyond Extract's curves: Simulate reads the scene's MyoArm as it is."""
