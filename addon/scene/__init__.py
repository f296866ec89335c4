"""Scene services, one module per stage: each reads the scene into plain data on the main
thread (``gather``), leaves the work to bpy-free code (``compute``, in ``analysis``/``sim``)
and writes the result back on the main thread (``apply``). Domain helpers (armature,
controls, rig, recordings, mocap) live beside them; ``arms/`` holds one room per arm (what
Simulate, Live, Adapt and Optimise do differently on the thesis arm and on MyoArm).

:func:`register` wires the property-update hooks of ``addon/props/hooks.py`` to the services.
"""


def register():
    from ..props import hooks
    from . import live, simulate

    hooks.set_hook("invalidate", live.invalidate)
    hooks.set_hook("show", simulate.show)
    hooks.set_hook("live", lambda scene, on: live.enable(scene) if on else live.disable())


def unregister():
    from ..props import hooks

    hooks.clear()
