"""MyoArm's Blender services: Simulate (the bake of its 7 DoF onto the rig), Adapt, Optimise; and
what the panels show of it (the flags below)."""

from . import adapt, optimise, simulate

KIND = "myoarm"
FULL_ROTATIONS = True  # full 3D rotations of the clavicle, upper arm, forearm and hand from the rig's rest pose
MUSCLE_PATHS = True  # optional muscle-path curves
PROTOCOL_SETTINGS = ("myoarm_protocol",)  # the Arm model panel: which DoF the muscles drive (All 7 DoF / Thesis protocol)
ADAPT_TITLE = "Muscle groups: F0 x 0.5-2, l_o x 0.8-1.2"
ADAPT_SETTINGS = ("adapt_seed",)  # the fit is one bounded least-squares solve (sim/myoarm/adapt.py): no restarts


def adapted(s):
    """Whether the scene's settings ``s`` hold adapted muscle-group scalings."""
    return bool(s.myoarm_scalings)
