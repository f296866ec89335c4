"""What the Blender layer uses of the command line, handed in at registration (never imported).

``cli`` reaches the Blender layer through ``addon/blend_inputs.py``; the other way round, the
package root's ``register()`` passes in what Blender needs of ``cli`` (today the batch engine,
``cli/batch_run.py``, and its step parser, ``cli/batch_steps.py``), so ``addon`` never imports
``cli`` and the packages form no circle.
"""

from ..errors import SynergistError

_BATCH = {}


def set_batch(run, steps):
    """``run``: the batch engine module (``run_batch``); ``steps``: its step module (``parse_steps``)."""
    _BATCH.update(run=run, steps=steps)


def clear():
    _BATCH.clear()


def batch():
    """(engine, steps) modules; a one-line error when the extension was not registered with them."""
    if not _BATCH:
        raise SynergistError("batch: the batch engine is not registered (enable the Synergist extension)")
    return _BATCH["run"], _BATCH["steps"]
