"""The results both arms return (bpy-free): one :data:`SimResult`, one :class:`OptResult`.

Angles in rad, rates in rad/s, times in s, r^2 per DoF name (``analysis.metrics``' rule).
"""

from collections import namedtuple
from dataclasses import dataclass, field

import numpy as np

SimResult = namedtuple("SimResult", "t q seconds act")
SimResult.__doc__ = ("One throw: t (T,) s sample times; q (T x dofs) rad, the arm's DoF (its ``dofs`` order) at t; "
                     "seconds: wall time of the rollout (s); act (T x muscles) muscle activations in [0, 1].")


@dataclass
class OptResult:
    """Result of a key optimisation (either arm's ``optimise_keys``)."""

    key_frames: np.ndarray      # K key frames (sample indices at rate_hz), shared by the c_i (or N x K)
    key_values: np.ndarray      # N x K values in [0, c_max_i] (c_max_i >= 1: may exceed 1)
    C: np.ndarray               # N x T dense coefficients from the keys, in [0, c_max_i]; never clip them
    q: np.ndarray               # T x dofs simulated joint angles (rad) with the optimised keys: exactly
                                # the arm's plain forward simulation of W C from q0, qd0
    r2_before: dict             # r^2 per DoF at the target frames, initial keys
    r2_after: dict              # r^2 per DoF at the target frames, optimised keys
    objective_before: float
    objective_after: float
    seconds: float              # wall time (s)
    iterations: int
    rollouts: float             # whole-throw simulations spent (linearisations included)
    seed: int
    message: str = ""
    cancelled: bool = False     # always False: a cancelled run raises errors.Cancelled (kept for old callers)
    q_before: np.ndarray = None  # T x dofs rad with the initial keys (where the arm keeps it)
    weights: dict = field(default_factory=dict)          # per-DoF weight of the objective (where given)
    r2_dense_before: dict = field(default_factory=dict)  # vs a dense reference, every frame
    r2_dense_after: dict = field(default_factory=dict)
    settings: object = None     # the settings used
    q0: np.ndarray = None       # (dofs,) rad, the initial pose the throw was simulated from
    qd0: np.ndarray = None      # (dofs,) rad/s, the initial rates
    c_max: np.ndarray = None    # (N,) upper bounds of the c_i: 1 / max_j W_ji, at least 1 and the given keys' max
    notes: list = field(default_factory=list)  # one line each: what the solve left out and why
    warm: object = None         # what a re-optimisation of the same problem can start from (MyoArm's
                                # sim.myoarm.optimise.WarmStart; in memory only)
    started_warm: bool = False  # this solve started from a given WarmStart (no march)

    def table(self, dofs=None):
        """Table 4.2-style rows: one per DoF (``dofs``, default those of ``r2_before``), r^2 before
        and after, and its weight."""
        return [{"dof": d, "weight": self.weights.get(d, 0.0), "r2_before": self.r2_before.get(d),
                 "r2_after": self.r2_after.get(d)} for d in (dofs or tuple(self.r2_before))]
