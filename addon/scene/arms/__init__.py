"""The Blender side of each arm, one room per arm: ``thesis/`` (three hinges, six muscles) and
``myoarm/`` (MyoArm's 7 DoF as full 3D rotations of the rig's clavicle, upper arm, forearm and
hand). A room is a package with ``simulate`` (gather extras, compute, bake, the live-update
hooks), ``adapt`` and ``optimise`` modules and the flags the panels read (``FULL_ROTATIONS``,
``MUSCLE_PATHS``, ``PROTOCOL_SETTINGS``, ``ADAPT_TITLE``, ``ADAPT_SETTINGS``, ``adapted(settings)``); ``common.py`` holds
what both share. The stage services (addon/scene/simulate.py, adapt.py, optimise.py, live.py)
and the panels look the room up with :func:`arm_room`, once, and never branch on the arm's name.
"""

from . import myoarm, thesis
from ...props import settings
from ....errors import SynergistError

ROOMS = {thesis.KIND: thesis, myoarm.KIND: myoarm}


def arm_room(of):
    """The room of ``of``: an arm kind ("thesis", "myoarm"), a stage's inputs (their ``kind``) or a
    scene (its Arm model setting)."""
    kind = of if isinstance(of, str) else getattr(of, "kind", None) or settings(of).sim.model
    room = ROOMS.get(kind)
    if room is None:
        raise SynergistError(f"arm model {kind!r} is not one of {', '.join(ROOMS)}")
    return room
