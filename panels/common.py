"""What the Synergist panels share: the base class and the cached values they draw.

:class:`SynergistPanel` puts every panel in 3D View > Sidebar > Synergist and draws the shared
header line (the running job's status and progress, from ``wm.synergist_job``) above the
panel's own ``draw_panel(context, layout, cfg)`` (``cfg`` = ``props.settings(context)``).

Nothing is parsed or recomputed in ``draw()``: values derived from data (the extraction
result's JSON, the bone map, key counts) come from :func:`cached`, which recomputes only when
the given key (cheap to build: names, lengths, the stored string) changes.
"""

import bpy

from ..addon import jobs
from ..addon.bridge import handlers
from ..addon.props import settings


class SynergistPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Synergist"

    def draw(self, context):
        draw_status(self.layout, context)
        self.draw_panel(context, self.layout, settings(context))

    def draw_panel(self, context, layout, cfg):
        raise NotImplementedError


def draw_status(layout, context):
    """The running (or last) job's status line, and its progress bar while it runs."""
    st = jobs.status(context)
    if st is None or not st.status:
        return
    layout.label(text=st.status, icon="INFO")
    if st.running:
        layout.prop(st, "progress", slider=True)


_CACHE = {}


def cached(name, key, compute):
    """``compute()``, recomputed only when ``key`` differs from the last call's for ``name``."""
    hit = _CACHE.get(name)
    if hit is not None and hit[0] == key:
        return hit[1]
    value = compute()
    _CACHE[name] = (key, value)
    return value


def clear_cache():
    _CACHE.clear()


@bpy.app.handlers.persistent
def _on_load_post(*_args):
    clear_cache()


def register():
    handlers.add("load_post", _on_load_post)


def unregister():
    clear_cache()
    handlers.remove("load_post", _on_load_post)
