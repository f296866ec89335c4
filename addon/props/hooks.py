"""Property update callbacks that reach the scene services, wired at registration.

A PropertyGroup's ``update=`` callbacks must exist when the class is defined, but the
services they notify (``addon/scene/live.py``, ``addon/scene/simulate.py``) read the
properties themselves. To keep the data flow one way (scene -> props, never back), the
callbacks call a named hook here and ``addon/scene/__init__.py: register`` sets the hooks:

- ``invalidate()``: the mapping, model or target changed (live mode re-gathers);
- ``show(scene, "SIM" | "TARGET")``: show the simulated or the target motion on the rig;
- ``live(scene, on)``: switch live simulation on or off.
"""

_HOOKS = {}


def set_hook(name, fn):
    _HOOKS[name] = fn


def clear():
    _HOOKS.clear()


def call(name, *args):
    """Call hook ``name`` (nothing when no service set it, e.g. before registration)."""
    fn = _HOOKS.get(name)
    return fn(*args) if fn is not None else None
