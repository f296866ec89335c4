"""All of Synergist's Blender properties, and one typed accessor to them.

- ``extract.py``: ``scene.synergist`` (recordings, channels, import options, EMG chain, NMF,
  key reduction, the rig and controls objects) and ``obj.synergist`` (marks a controls object);
- ``sim.py``: ``scene.synergist_sim`` (bone mapping, model, target, adaptation, optimisation);
- ``study.py``: ``scene.synergist_study`` (the multi-subject study and its result summary);
- ``preferences.py``: the add-on preferences;
- ``hooks.py``: update callbacks into the scene services (set at registration).

Read settings through :func:`settings` rather than ``scene.synergist*`` directly::

    s = settings(context)          # or settings(scene)
    s.extract.n_max, s.sim.opt_method, s.study.seed, s.prefs
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Optional

if TYPE_CHECKING:  # the classes, for type checkers and editors (no bpy import at run time here)
    import bpy

    from .extract import SYNERGIST_PG_settings
    from .preferences import SynergistPreferences
    from .sim import SYNERGIST_PG_sim
    from .study import SYNERGIST_PG_study


@dataclass(frozen=True)
class Settings:
    """The property groups of one scene (and the add-on preferences, None when the extension
    is not enabled as an add-on, e.g. in tests that call ``register()``)."""

    scene: bpy.types.Scene
    extract: SYNERGIST_PG_settings  # scene.synergist
    sim: SYNERGIST_PG_sim  # scene.synergist_sim
    study: SYNERGIST_PG_study  # scene.synergist_study
    prefs: Optional[SynergistPreferences]


def settings(context_or_scene=None):
    """:class:`Settings` of a context's scene, of a scene, or (None) of ``bpy.context``."""
    import bpy

    from . import preferences

    obj = context_or_scene if context_or_scene is not None else bpy.context
    scene = obj if isinstance(obj, bpy.types.Scene) else obj.scene
    context = obj if not isinstance(obj, bpy.types.Scene) else bpy.context
    return Settings(scene, scene.synergist, scene.synergist_sim, scene.synergist_study,
                    preferences.get(context))
