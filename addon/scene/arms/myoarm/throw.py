"""Throw to Target on MyoArm (addon/scene/throw.py looks this room up): the throw Simulate bakes
(``simulate.compute``: Simulate's model with the scene's scalings, the controls' rows through
its muscle map, from MyoArm's reference pose, riding on the rig's thorax) bound for
``sim.direct.direct`` as ``workflows.direct_files`` binds the CLI's.

The trunk places MyoArm's thorax on the rig's in world axes, shifted horizontally so that it
starts above the model's own sternal notch (``sim.myoarm.base.from_thorax``): :func:`scene_shift`
undoes that shift for the target and the reported points; the release velocity is in the
scene's axes. MyoArm's segments keep their published lengths and the bake poses the rig by
rotations, so the rig's hand is not the model's: ``throw.apply`` starts the ball from the rig's
hand with the model's velocity and reports the offset (``hand_offset_m``)."""

import numpy as np

from . import simulate as simulate_myoarm


def hand_bone(sim):
    """The hand bone of MyoArm's simulation inputs ``sim``."""
    return sim.bones.hand


def throw_arm(sim, W, threads, hand=None):
    """(the ``sim.direct.Throw`` of the scene's MyoArm, W (muscles x N) in its muscle rows for the
    controls' weights ``W`` (channels x N), :func:`scene_shift`) (bpy-free). ``hand``: unused
    (this room has no ``scene_hand``: the goals are measured on the model's hand, shifted)."""
    from .....sim import direct

    a = simulate_myoarm.arm(sim.scalings)
    mm = a.muscle_map(sim.muscles)
    base = simulate_myoarm.trunk(a.model, sim.rest, sim.chest_world, sim.rate_hz)
    throw = direct.Throw(a, sim.rate_hz, base=base, threads=threads, baseline=mm.baseline())
    return throw, mm.weights(W), scene_shift(a.model, sim)


def scene_shift(model, sim):
    """(3,) m, scene = model world + this: the rig's sternal notch at the first frame (the chest
    bone's tail, as ``simulate.trunk`` places the thorax) less the model's, horizontally."""
    from .....sim.myoarm import spec as Sp

    chest = np.asarray(sim.chest_world[0], dtype=float)
    rest = sim.rest
    length = float(np.linalg.norm(rest.chest[1] - rest.chest[0])) if rest.chest is not None else 0.0
    notch = chest[:3, 3] + chest[:3, 1] * length
    return np.r_[notch[:2] - np.asarray(Sp.base_point(model), dtype=float)[:2], 0.0]
