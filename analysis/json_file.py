"""Read a JSON input file, or say in one line which file could not be read (bpy-free).

The one reader of the JSON inputs (synergies, arm descriptions, targets) of the verbs, the
demo and the scene services: a missing file or bad JSON is an ``errors.SynergistError``
naming the file and what it should hold, never a traceback.
"""

import json
from pathlib import Path

from ..errors import SynergistError


def read_json(path, what):
    """The parsed JSON of ``path``; ``what`` names its content in the error ("synergies")."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise SynergistError(f"{path}: cannot read the {what} ({' '.join(str(exc).split())})") from None

