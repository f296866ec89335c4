"""Add and remove ``bpy.app.handlers`` callbacks once (re-registration never doubles them)."""

import bpy


def add(kind, fn):
    """Append ``fn`` to ``bpy.app.handlers.<kind>`` (e.g. "load_post") unless it is there."""
    handlers = getattr(bpy.app.handlers, kind)
    if fn not in handlers:
        handlers.append(fn)


def remove(kind, fn):
    handlers = getattr(bpy.app.handlers, kind)
    if fn in handlers:
        handlers.remove(fn)
