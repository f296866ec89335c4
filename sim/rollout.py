"""What rollouts of either arm share (bpy-free): the persistent ``mujoco.rollout.Rollout`` pools
and the physics steps per sample of a control rate."""

import mujoco
import mujoco.rollout
import numpy as np

from ..errors import SynergistError

_ROLLOUTS = {}  # nthread -> persistent mujoco.rollout.Rollout


def rollout_pool(nthread):
    """The persistent ``mujoco.rollout.Rollout`` with ``nthread`` threads (0: calling thread)."""
    pool = _ROLLOUTS.get(nthread)
    if pool is None:
        pool = _ROLLOUTS[nthread] = mujoco.rollout.Rollout(nthread=nthread)
    return pool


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
