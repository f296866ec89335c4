"""What rollouts of either arm share (bpy-free): the persistent ``mujoco.rollout.Rollout`` pools
and the physics steps per sample of a control rate."""

import os
import threading

import mujoco
import mujoco.rollout
import numpy as np

from ..errors import SynergistError

_ROLLOUTS = {}  # nthread (0: per calling thread) -> persistent mujoco.rollout.Rollout


# A batch worker (``cli/batch_run.py``) sets this to 1 so that its rollouts run in the calling
# thread: one worker per core, no oversubscription. Unset: the callers' own thread counts.
THREADS_ENV = "SYNERGIST_ROLLOUT_THREADS"


def rollout_pool(nthread):
    """The persistent ``mujoco.rollout.Rollout`` with ``nthread`` threads (0: calling thread).

    With ``SYNERGIST_ROLLOUT_THREADS=1`` (a batch worker) every pool runs in the calling thread
    (the results are the same: each rollout is deterministic whatever the thread count)."""
    if nthread > 1 and threads_allowed(nthread) == 1:
        return _SingleThread(rollout_pool(0))
    key = (nthread, threading.get_ident()) if nthread == 0 else nthread  # a Rollout is not thread-safe
    pool = _ROLLOUTS.get(key)
    if pool is None:
        pool = _ROLLOUTS[key] = mujoco.rollout.Rollout(nthread=nthread)
    return pool


def threads_allowed(n):
    """``n`` threads, or 1 in a batch worker (``SYNERGIST_ROLLOUT_THREADS=1``)."""
    return 1 if os.environ.get(THREADS_ENV, "").strip() in ("0", "1") else int(n)


class _SingleThread:
    """A calling-thread pool standing in for a threaded one: takes the first of the MjData
    given for the threads and drops ``chunk_size``."""

    nthread = 0

    def __init__(self, pool):
        self.pool = pool

    def rollout(self, model, data, *args, **kwargs):
        if isinstance(data, (list, tuple)):
            data = list(data[:1])
        kwargs.pop("chunk_size", None)
        return self.pool.rollout(model, data, *args, **kwargs)


def steps_per_sample(model, rate_hz, what="simulation"):
    """Physics steps per sample of ``rate_hz`` (Hz); a rate that is not a whole fraction of the
    physics rate is a one-line error naming ``what``."""
    if not (isinstance(rate_hz, (int, float)) and np.isfinite(rate_hz) and rate_hz > 0):
        raise SynergistError(f"{what}: rate_hz = {rate_hz!r} must be a positive number")
    k = 1.0 / (rate_hz * model.opt.timestep)
    n = int(round(k))
    if n < 1 or abs(k - n) > 1e-6:
        raise SynergistError(f"{what}: rate {rate_hz} Hz is not a whole fraction of the "
                             f"{1.0 / model.opt.timestep:g} Hz physics rate")
    return n
