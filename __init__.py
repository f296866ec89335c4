"""Synergist: muscle-synergy driven characters in Blender.

The repository root is the extension. ``analysis`` and ``sim`` are bpy-free and import
without Blender; everything that needs bpy is imported lazily from ``register``, which is
also where the Blender layer (``addon``) and the command line (``cli``) are wired together:
the ``synergist`` CLI command is ``cli.blender_handler`` and the batch engine goes into
``addon/seams.py``, so ``addon`` never imports ``cli``.
"""

__version__ = "0.1.0"


def register():
    from .addon import registration, seams
    from .cli import batch_run, batch_steps, blender_handler

    seams.set_batch(batch_run, batch_steps)
    registration.register(cli_handler=blender_handler)


def unregister():
    from .addon import registration

    registration.unregister()
