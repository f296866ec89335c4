"""Joint-angle sensitivities of a simulated throw to its excitations (bpy-free).

The simulation (``sim/thesis/simulate.py``) holds excitations u_k (6,) over each 10 ms sample
interval (zero-order hold onto 1 ms physics steps). Seen at the samples it is a discrete map
x_{k+1} = f(x_k, u_k) on the state x = (qpos, qvel, act). This module linearises that map
along a trajectory, A_k = df/dx, B_k = df/du, by forward differences of one-interval
rollouts, all (T - 1) (nx + nu) of them in ONE batched, multithreaded ``mujoco.rollout``
call, then propagates S_{k+1} = A_k S_k + B_k G_k for any number of decision variables
(G_k = du_k/dp): the cost is about nx + nu + 1 = 19 throws whatever the number of variables,
against one throw per variable for finite differences of whole rollouts.

Muscle activation switches time constant with the sign of u - act (MuJoCo's muscle dynamics:
the fast activation one when u > act, the slow deactivation one below), so where u == act (a
muscle settled off, u = act = 0, the usual state of a synergy that is off, or saturated) the
map is piecewise linear: which branch a perturbation takes depends on its own du - dact. There
:meth:`linearise` measures both branches and :meth:`angle_sensitivities` picks one per decision
variable (a single Jacobian there was 5x off for keys of a synergy that is off).

The arm must have no kinematic (servo) DoFs. :class:`ArmRollout` reproduces
``simulate.simulate`` exactly (same initial state: the model's keyframe pose or ``q0``,
activations settled at u_0; checked by the tests), on a moving trunk too (``base``: a
``sim.base.BaseTrajectory`` for a model built with ``settings.base``; the base's controls are
fixed inputs, so they enter every rollout and linearisation but are not differentiated).
"""

import mujoco
import numpy as np

from ...errors import SynergistError
from . import simulate as S

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


def clipped_derivative(u_raw, raw):
    """d clip(u_raw, 0, 1) / dp (T x 6 x n) from ``raw`` = d u_raw / dp: at a bound, the one-sided
    derivative into the range (W, C >= 0 sit at u = 0 wherever the synergies driving a muscle are
    off: a zero there hides what raising their keys does, and the solver stalls)."""
    u = np.asarray(u_raw)[:, :, None]
    return np.where(u <= 0.0, np.maximum(raw, 0.0), np.where(u >= 1.0, np.minimum(raw, 0.0), raw))


class ArmRollout:
    """Batched rollouts of one arm model returning the full state at every sample.

    ``rate_hz`` (Hz) sample rate of the excitations; ``q0`` (3,) rad / ``qd0`` (3,) rad/s
    initial pose and rates (default as ``simulate.simulate``); ``threads`` worker threads;
    ``base`` the trunk's trajectory (``sim.base.BaseTrajectory``, the throw's frames) or None.
    """

    clipped_derivative = staticmethod(clipped_derivative)

    def __init__(self, model, rate_hz=100.0, q0=None, qd0=None, threads=2, base=None):
        self.model = model
        self.info = S.model_info(model)
        if self.info["servos"]:
            raise SynergistError("optimisation: arms with kinematic DoFs "
                                 f"({', '.join(self.info['servos'])}) are not supported")
        k = 1.0 / (float(rate_hz) * model.opt.timestep) if rate_hz and rate_hz > 0 else 0.0
        self.n_sub = int(round(k))
        if self.n_sub < 1 or abs(k - self.n_sub) > 1e-6:
            raise SynergistError(f"optimisation: rate {rate_hz!r} Hz is not a whole fraction of "
                                 f"the {1.0 / model.opt.timestep:g} Hz physics rate")
        self.rate_hz = float(rate_hz)
        self.threads = max(1, int(threads))
        # copies: a caller changing its arrays later cannot move this rollout's start
        self.q0 = None if q0 is None else np.array(q0, dtype=float)
        self.qd0 = None if qd0 is None else np.array(qd0, dtype=float)
        self.nx = model.nq + model.nv + model.na  # the perturbed part of the state
        self.qcols = self.info["qadr"]            # joint angles inside the full state
        self.xcols = np.arange(1, 1 + self.nx)    # qpos, qvel, act inside the full state
        self.datas = [mujoco.MjData(model) for _ in range(self.threads)]
        self.pool = S.rollout_pool(self.threads)
        self.rollouts = 0  # whole-throw equivalents simulated so far
        self.base, self._base_ctrl = base, None
        if base is not None:
            S._check_base(self.info, base, base.n_frames, self.rate_hz)
            self._base_ctrl = base.controls(self.n_sub, model.opt.timestep)  # ((T-1) n_sub) x 6

    def start_pose(self):
        """(q0 (3,) rad, qd0 (3,) rad/s) every rollout starts from (defaults resolved)."""
        m, info = self.model, self.info
        q0 = self.q0
        if q0 is None:
            q0 = m.key_qpos[0, info["qadr"] - 1] if m.nkey else np.zeros(3)
        qd0 = np.zeros(3) if self.qd0 is None else self.qd0
        return np.array(q0, dtype=float), np.array(qd0, dtype=float)

    def initial_state(self, u0):
        """Full-physics states (B x nstate) for first excitations ``u0`` (B x 6): the model's
        reset state with the pose q0 (default: the model's first keyframe), rates qd0
        (default 0) and activations settled at u0, as ``simulate.simulate`` starts."""
        u0 = np.atleast_2d(u0)
        m, info = self.model, self.info
        data = self.datas[0]
        mujoco.mj_resetData(m, data)
        q0 = self.q0
        if q0 is None:
            q0 = m.key_qpos[0, info["qadr"] - 1] if m.nkey else np.zeros(3)
        qd0 = np.zeros(3) if self.qd0 is None else self.qd0
        if np.shape(q0) != (3,) or np.shape(qd0) != (3,):
            raise SynergistError(f"optimisation: q0 {np.shape(q0)} / qd0 {np.shape(qd0)} must "
                                 "hold 3 angles (rad, rad/s)")
        state = np.empty((u0.shape[0], info["nstate"]))
        mujoco.mj_getState(m, data, state[0], _FULL)
        state[:] = state[0]
        state[:, info["qadr"]] = q0
        state[:, 1 + m.nq + info["vadr"]] = qd0
        state[:, info["act_state"]] = np.clip(u0, 0.0, 1.0)
        if self.base is not None:
            state[:, 1 + info["base"]["qadr"]] = self.base.qpos[0]
            state[:, 1 + m.nq + info["base"]["vadr"]] = self.base.qvel[0]
        return state

    def _controls(self, u):
        full = np.zeros(u.shape[:-1] + (self.model.nu,))
        full[..., self.info["muscles"]] = np.clip(u, 0.0, 1.0)
        return full

    def step_controls(self, ctrl):
        """(per-step controls (B x (T-1) n_sub x nu), initial states (B x nstate)) of :meth:`run`."""
        ctrl = np.asarray(ctrl, dtype=float)
        T = ctrl.shape[1]
        state0 = self.initial_state(ctrl[:, 0])
        controls = np.repeat(self._controls(ctrl[:, :-1]), self.n_sub, axis=1)
        if self.base is not None:
            if T != self.base.n_frames:
                raise SynergistError(f"optimisation: the trunk trajectory has {self.base.n_frames} frames, "
                                     f"the excitations {T}")
            controls[:, :, self.info["base"]["act"]] = self._base_ctrl[None]
        return controls, state0

    def run(self, ctrl):
        """Roll out excitations ``ctrl`` (B x T x 6) in [0, 1]; returns states (B x T x nstate)
        at the samples (state[:, 0] the initial state)."""
        ctrl = np.asarray(ctrl, dtype=float)
        B, T = ctrl.shape[:2]
        controls, state0 = self.step_controls(ctrl)
        nstep = (T - 1) * self.n_sub
        out = np.empty((B, nstep, self.info["nstate"]))
        self.pool.rollout([self.model] * B, self.datas, state0, controls, nstep=nstep,
                          state=out, skip_checks=True,
                          chunk_size=max(1, B // (2 * self.threads)))
        self.rollouts += B
        idx = np.arange(1, T) * self.n_sub - 1
        return np.concatenate([state0[:, None], out[:, idx]], axis=1)

    def angles(self, states):
        """Joint angles (... x T x 3) rad from states returned by :meth:`run`."""
        return states[..., self.qcols]

    def linearise(self, states, ctrl, eps=1e-6, branches=False):
        """A (T-1 x nx x nx) and B (T-1 x nx x 6) of the sample map along one trajectory.

        ``states`` (T x nstate) from :meth:`run`, ``ctrl`` (T x 6) its excitations. One-sided
        differences of size ``eps``, pointing away from the nearer bound of u and act in [0, 1].
        ``branches``: also return, for the samples where a muscle's u == act (the dynamics'
        switch), the other branch's act column of A and u column of B (a :class:`Branches`, for
        :meth:`angle_sensitivities`).
        """
        T = states.shape[0]
        nx, nu = self.nx, ctrl.shape[1]
        x = states[:-1, self.xcols]                        # (T-1) x nx
        u = np.clip(ctrl[:-1], 0.0, 1.0)                   # (T-1) x nu
        act_cols = np.arange(self.model.nq + self.model.nv, nx)
        hx = np.full((T - 1, nx), eps)
        hx[:, act_cols] = np.where(x[:, act_cols] > 0.5, -eps, eps)
        hu = np.where(u > 0.5, -eps, eps)
        npert = 1 + nx + nu
        s0 = np.repeat(states[:-1, None, :], npert, axis=1)  # (T-1) x npert x nstate
        c0 = np.repeat(u[:, None, :], npert, axis=1)
        j = np.arange(nx)
        s0[:, 1 + j, self.xcols[j]] += hx
        j = np.arange(nu)
        c0[:, 1 + nx + j, j] += hu
        B_ = (T - 1) * npert
        out = np.empty((B_, self.n_sub, self.info["nstate"]))
        controls = np.repeat(self._controls(c0.reshape(B_, 1, nu)), self.n_sub, axis=1)
        if self.base is not None:  # interval k's own base controls, for each of its perturbations
            bc = self._base_ctrl[:(T - 1) * self.n_sub].reshape(T - 1, 1, self.n_sub, -1)
            controls.reshape(T - 1, npert, self.n_sub, -1)[:, :, :, self.info["base"]["act"]] = bc
        self.pool.rollout([self.model] * B_, self.datas, s0.reshape(B_, -1), controls,
                          nstep=self.n_sub, state=out,
                          skip_checks=True, chunk_size=max(1, B_ // (8 * self.threads)))
        self.rollouts += B_ / (T - 1)
        xe = out[:, -1, self.xcols].reshape(T - 1, npert, nx)
        A = (xe[:, 1:1 + nx] - xe[:, :1]) / hx[:, :, None]           # (T-1) x nx(j) x nx(i)
        Bm = (xe[:, 1 + nx:] - xe[:, :1]) / hu[:, :, None]
        A, Bm = np.swapaxes(A, 1, 2), np.swapaxes(Bm, 1, 2)
        if not branches:
            return A, Bm
        return A, Bm, self._branches(states, u, x, xe, hu, A, Bm, eps)

    def _branches(self, states, u, x, xe, hu, A, Bm, eps):
        """The other branch at each sample k and muscle m where u == act (within ``eps``).

        A's act column came from act alone moved by s eps (s = sign of hu: the branch of du - dact
        = -s), B's u column from u alone (branch +s). Two more one-interval runs per switch: act by
        s eps / 2 with u by s eps (branch +s: A's column against the u-alone run), and act by s eps
        with u by s eps / 2 (branch -s: B's column against the act-alone run)."""
        nx = self.nx
        act_x = self.info["act_state"] - 1                 # each muscle's activation inside x
        k, m = np.nonzero(np.abs(u - x[:, act_x]) <= eps)
        if k.size == 0:
            return Branches(k, m, np.zeros(0), np.zeros((0, nx)), np.zeros((0, nx)))
        h = hu[k, m]
        B_ = 2 * k.size
        s0 = np.repeat(states[k][:, None, :], 2, axis=1)  # switch x 2 x nstate
        c0 = np.repeat(u[k][:, None, :], 2, axis=1)
        col = self.xcols[act_x[m]]
        s0[np.arange(k.size), 0, col] += 0.5 * h
        c0[np.arange(k.size), 0, m] += h
        s0[np.arange(k.size), 1, col] += h
        c0[np.arange(k.size), 1, m] += 0.5 * h
        out = np.empty((B_, self.n_sub, self.info["nstate"]))
        controls = np.repeat(self._controls(c0.reshape(B_, 1, -1)), self.n_sub, axis=1)
        if self.base is not None:
            bc = self._base_ctrl[:(len(u)) * self.n_sub].reshape(len(u), self.n_sub, -1)[k]
            controls.reshape(k.size, 2, self.n_sub, -1)[:, :, :, self.info["base"]["act"]] = bc[:, None]
        self.pool.rollout([self.model] * B_, self.datas, s0.reshape(B_, -1), controls, nstep=self.n_sub,
                          state=out, skip_checks=True, chunk_size=max(1, B_ // (8 * self.threads)))
        self.rollouts += B_ / len(u)
        xe2 = out[:, -1, self.xcols].reshape(k.size, 2, nx)
        run_u = xe[k, 1 + nx + m]                          # u alone
        run_act = xe[k, 1 + act_x[m]]                      # act alone
        A_other = (xe2[:, 0] - run_u) / (0.5 * h)[:, None]
        B_other = (xe2[:, 1] - run_act) / (0.5 * h)[:, None]
        return Branches(k, m, np.sign(h), A_other - A[k, :, act_x[m]], B_other - Bm[k, :, m])

    def angle_sensitivities(self, A, B, G, G0_act=None, branches=None):
        """dq_k/dp (T x 3 x n) from the linearisation and G (T x 6 x n) = du_k/dp.

        The initial activations equal the clipped u_0 (settled start), so they move with
        u_0: ``G0_act`` (6 x n) overrides that derivative (default G[0]). ``branches`` (from
        ``linearise(..., branches=True)``): where u == act, each variable p takes the branch of
        its own du - dact (A's act column and B's u column of that branch).
        """
        T, n = G.shape[0], G.shape[2]
        Sx = np.zeros((self.nx, n))
        Sx[self.info["act_state"] - 1] = G[0] if G0_act is None else G0_act
        q_rows = self.qcols - 1
        out = np.empty((T, len(q_rows), n))
        out[0] = Sx[q_rows]
        for k, Sx in enumerate(self.propagate(A, B, G, Sx, branches)):
            out[k + 1] = Sx[q_rows]
        return out

    def propagate(self, A, B, G, Sx, branches=None):
        """Yield the state sensitivities S_{k+1} = A_k S_k + B_k G_k (nx x n) for k = 0 .. len(A) - 1
        from S_0 = ``Sx``; where u == act (``branches``), each column takes its own branch."""
        act_x = self.info["act_state"] - 1
        at = {} if branches is None else branches.by_sample()
        for k in range(len(A)):
            nxt = A[k] @ Sx + B[k] @ G[k]
            if k in at:  # the muscles m at their switch: each column p on the branch of its du - dact
                m, s, dA, dB = at[k]
                du, dact = G[k, m], Sx[act_x[m]]                      # switches x n
                plus = s[:, None] * (du - dact) > 0  # the u-alone branch: A's other column; else B's other one
                nxt += dA.T @ np.where(plus, dact, 0.0) + dB.T @ np.where(plus, 0.0, du)
            Sx = nxt
            yield Sx


class Branches:
    """The samples ``k`` and muscles ``m`` (arrays) where u == act, the sign ``s`` of their
    perturbations, and the other branch's columns as differences from A's act column (``dA``) and
    B's u column (``dB``), each (switches x nx)."""

    def __init__(self, k, m, s, dA, dB):
        self.k, self.m, self.s, self.dA, self.dB = k, m, s, dA, dB

    def by_sample(self):
        """{k: (m, s, dA, dB)} of each sample's switches (arrays, one row per muscle)."""
        return {int(k): (self.m[self.k == k], self.s[self.k == k], self.dA[self.k == k], self.dB[self.k == k])
                for k in np.unique(self.k)}
