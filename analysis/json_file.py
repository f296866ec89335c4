"""Read a JSON input file, or say in one line which file could not be read (bpy-free).

The one reader of the JSON inputs (synergies, arm descriptions, targets) of the verbs, the
demo and the scene services: a missing file or bad JSON is an ``errors.SynergistError``
naming the file and what it should hold, never a traceback.
"""

from ..errors import SynergistError
from . import bounded_input


def read_json(path, what):
    """The parsed JSON of ``path``; ``what`` names its content in the error ("synergies").

    Through :mod:`analysis.bounded_input`: at most 256 MiB, UTF-8, nesting and integer length
    bounded, every refusal one line naming the file."""
    doc = bounded_input.load_doc(path, what, max_bytes=bounded_input.JSON_BYTES, fmt="json", strict=False)
    if not isinstance(doc, dict):  # every JSON input of the verbs is an object
        raise SynergistError(f"{path}: the {what} must be a JSON object, not {type(doc).__name__}")
    return doc

