"""Synergist: muscle-synergy driven characters in Blender.

The repository root is the extension. ``analysis`` and ``sim`` are bpy-free and import
without Blender; everything that needs bpy is imported lazily from ``register``.
"""

__version__ = "0.1.0"


def register():
    from .addon import registration

    registration.register()


def unregister():
    from .addon import registration

    registration.unregister()
