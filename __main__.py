"""``python -m synergist <verb> ...``: the same handler as ``blender -b -c synergist <verb>``."""

import os
import sys

from .cli import main

code = main(sys.argv[1:])
if "bpy" in sys.modules:
    import bpy

    from .addon import registration

    if registration.is_registered():
        # A verb registered the extension's classes in this bpy module: unregister before exit
        # (the bpy 4.5 module crashes in its exit cleanup with classes still registered).
        registration.unregister()
    if bpy.app.version < (4, 4, 0):
        # The bpy 4.2 module crashes in its exit cleanup once properties with Python callbacks
        # were ever registered; every output is written and closed by now.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
sys.exit(code)
