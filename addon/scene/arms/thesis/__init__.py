"""The thesis arm's Blender services: Simulate (the three hinge angles baked onto the mapped bones),
Adapt (Eq 4.8), Optimise; and what the panels show of it (the flags below)."""

from . import adapt, optimise, simulate

KIND = "thesis"
FULL_ROTATIONS = False  # hinge angles on the three mapped bones (the rest of each rotation is the mocap's)
MUSCLE_PATHS = False  # no muscle-path curves
PROTOCOL_SETTINGS = ()  # no protocol choice: its three hinges are all muscle-driven
ADAPT_TITLE = "Muscle adaptation (Eq 4.8)"
ADAPT_SETTINGS = ("adapt_starts", "adapt_seed")  # the Simulation panel's adaptation row


def adapted(s):
    """Whether the scene's settings ``s`` hold an adapted arm."""
    return bool(s.adapted_desc)
