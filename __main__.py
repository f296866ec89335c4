"""``python -m synergist <verb> ...``: the same handler as ``blender -b -c synergist <verb>``."""

import sys

from .addon.cli import main

sys.exit(main(sys.argv[1:]))
