"""Athlete strength for MyoArm: bounded per-group F0 factors from a motion's torque demand (bpy-free).

MoBL-ARMS's F0 are a 50th-percentile adult male's (Holzbaur et al. 2005); a pitcher's arm asks
more. For each muscle group of ``spec.MUSCLE_GROUPS`` the factor is the demand-to-capacity
ratio of the DoF that group moves (``GROUP_DOFS``), over the frames where that DoF's demand is
large (at least ``active`` of its peak):

    ratio_d(t) = |tau_d(t)| / capacity_d(t, sign tau_d(t))

with ``capacity`` the torque every muscle at full activation gives at the recorded state
(force-length-velocity and passive force through ``sim.myoarm.motion.torque_maps``), and the
group's factor the ``percentile`` of those ratios over its DoF, clipped into [1,
``spec.MAX_STRENGTH_FACTOR``] (3). The unclipped value is reported beside it: above 3 the
model cannot carry the motion with plausible muscles, and the report says so in one line.
"""

import numpy as np

from . import motion as MM
from . import spec as Sp

CAPACITY_FLOOR_NM = 1.0  # a direction the muscles can hardly pull (capacity < 1 N m) counts as 1 N m, so the
# reported need stays a ratio of torques (a 1e-6 floor reported 1.4e7 x on pitch 001002's shoulder)
GROUP_DOFS = {"shoulder": ("elv_angle", "shoulder_elv", "shoulder_rot"), "elbow": ("elbow_flexion",),
              "forearm": ("pro_sup",), "wrist": ("flexion", "deviation")}


def capacity(model, inv):
    """(positive, negative) torque capacity (T x 7 N m) of every muscle at full activation at the
    states of ``inv`` (``sim.myoarm.motion.inverse_dynamics``): the passive part included."""
    A, c, _ = MM.torque_maps(model, inv)
    return np.clip(A, 0.0, None).sum(axis=2) + c, np.clip(A, None, 0.0).sum(axis=2) + c


def fit(model, inv, percentile=90.0, active=0.2, frames=None, dofs=None):
    """{"factors": {group: x in [1, 3]}, "needed": {group: unclipped ratio}, "published_F0_N":
    {group: sum of the group's published F0}, "rule": text, "notes": [...]} for the motion of
    ``inv`` on ``model`` (built with published F0); ``frames`` optional index of the frames to
    use (default all); ``dofs`` the muscle-driven DoF (default all seven): a group none of whose
    DoF is muscle-driven keeps factor 1."""
    driven = None if dofs is None else list(dofs)
    pos, neg = capacity(model, inv)
    tau = inv.tau if frames is None else inv.tau[frames]
    if frames is not None:
        pos, neg = pos[frames], neg[frames]
    cap = np.where(tau >= 0.0, pos, -neg)
    ratio = np.abs(tau) / np.maximum(cap, CAPACITY_FLOOR_NM)
    from . import simulate as MSim

    inf = MSim.info(model)
    f0 = model.actuator_gainprm[inf.muscles, 2]
    out = {"factors": {}, "needed": {}, "published_F0_N": {}, "notes": [],
           "rule": (f"per group: the {percentile:g}th percentile of |demand| / capacity at full activation over "
                    f"the frames where its DoF's demand is at least {active:g} of the peak, clipped to "
                    f"[1, {Sp.MAX_STRENGTH_FACTOR:g}]")}
    for g, group_dofs in GROUP_DOFS.items():
        members = [i for i, n in enumerate(inf.muscle_names) if Sp.muscle_group(n) == g]
        if not members:
            continue
        vals = []
        own = [d for d in group_dofs if d in (Sp.DOFS if driven is None else driven)]
        if not own:
            continue
        for d in own:
            j = Sp.DOFS.index(d)
            a = np.abs(tau[:, j])
            big = a >= active * max(float(a.max()), 1e-9)
            vals.append(ratio[big, j])
        need = float(np.percentile(np.concatenate(vals), percentile)) if vals else 1.0
        out["needed"][g] = round(need, 3)
        out["factors"][g] = round(float(np.clip(need, 1.0, Sp.MAX_STRENGTH_FACTOR)), 3)
        out["published_F0_N"][g] = round(float(f0[members].sum()), 1)
        if need > Sp.MAX_STRENGTH_FACTOR:
            out["notes"].append(f"the {g} muscles would need {need:.1f}x their published F0 to carry this motion "
                                f"({', '.join(own)}); capped at {Sp.MAX_STRENGTH_FACTOR:g}x, the rest is residual")
    return out
