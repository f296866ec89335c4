"""The stage modules of an arm room that its package does not import itself: From Motion
(``arms/<arm>/from_motion.py``) and Throw to Target (``arms/<arm>/throw.py``), looked up by the
arm (:func:`arms.arm_room`) and never by a branch on its name."""

from importlib import import_module

from . import arm_room


def stage(of, name):
    """The module ``name`` ("from_motion", "throw") of the room of ``of`` (an arm kind, a stage's
    inputs with a ``kind``, or a scene)."""
    return import_module(f".{name}", arm_room(of).__name__)
