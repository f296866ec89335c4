"""The one exception type for bad input and failed runs (bpy-free).

Its message is a single line that names the file, channel, bone or value at fault and what
is wrong; the command line prints it without a traceback and operators report it.
"""


class SynergistError(ValueError):
    """A user-facing error with a one-line message."""


class Cancelled(Exception):
    """A long computation stopped because the user cancelled it (Esc, or a cancel callback).

    The one cancellation signal of every stage: compute functions raise it from their progress
    callback; the job runner catches it and applies nothing.
    """
