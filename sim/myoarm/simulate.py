"""Forward simulation of MyoArm: muscle excitations (+ the trunk's trajectory) -> 7 arm DoF.

Excitations are sampled at ``rate_hz`` and held (zero-order hold) over the physics steps, as
in ``sim/thesis/simulate.py`` for the thesis arm; the angles come back at the sample times
t_k = k / rate_hz (q[0] the initial pose). Activations start settled at the first
excitations. All stepping runs inside ``mujoco.rollout`` (persistent thread pools from
``sim.rollout.rollout_pool``), one ``MjData`` per thread.

The seven outputs are the MoBL-ARMS coordinates :data:`spec.DOFS` (rad). With the coupled
girdle, the ten clavicle/scapula joints follow ``shoulder_elv`` through the model's equality
constraints (their initial values are put on those constraints); ``shoulder1_r2`` follows
``-elv_angle``. With a base (``Options.base``), :class:`base.BaseTrajectory` prescribes the
trunk; without one the trunk stays at rest (the model's ``base_*`` controls then hold it).
"""

import time

import mujoco
import numpy as np

from ...analysis import metrics
from ...errors import SynergistError
from .. import rollout as R
from ..results import SimResult  # noqa: F401  (the one result of both arms)
from . import spec as Sp

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


class Info:
    """Indices of one compiled MyoArm: DoF addresses, muscles, base joints and actuators."""

    def __init__(self, model):
        self.model = model
        name = lambda kind, i: mujoco.mj_id2name(model, kind, i) or ""  # noqa: E731
        try:
            jid = [model.joint(Sp.JOINT[d]).id for d in Sp.DOFS]
        except KeyError as exc:
            raise SynergistError(f"myoarm: the model lacks the arm joint {exc}") from None
        self.qadr = np.array([model.jnt_qposadr[j] for j in jid])
        self.vadr = np.array([model.jnt_dofadr[j] for j in jid])
        self.range = model.jnt_range[jid].copy()
        self.muscles = np.array([a for a in range(model.nu) if model.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_MUSCLE])
        self.muscle_names = tuple(name(mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in self.muscles)
        self.act_adr = np.array([model.actuator_actadr[a] for a in self.muscles])
        self.base_act = []
        self.base_qadr, self.base_vadr = [], []
        for d in Sp.BASE_DOFS:
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, d)
            if j >= 0:
                self.base_qadr.append(model.jnt_qposadr[j])
                self.base_vadr.append(model.jnt_dofadr[j])
                self.base_act.append(model.actuator(d).id)
        self.has_base = len(self.base_act) == len(Sp.BASE_DOFS)
        # prescribed arm DoF (Options.kinematic): driven like the base, their columns after the base's
        self.kinematic = Sp.kinematic_dofs(model)
        for d in self.kinematic:
            j = model.joint(Sp.JOINT[d]).id
            self.base_qadr.append(model.jnt_qposadr[j])
            self.base_vadr.append(model.jnt_dofadr[j])
            self.base_act.append(model.actuator(Sp.KIN_PREFIX + d).id)
        self.base_qadr, self.base_vadr = np.array(self.base_qadr, int), np.array(self.base_vadr, int)
        self.base_act = np.array(self.base_act, int)
        self.kin_idx = np.array([Sp.DOFS.index(d) for d in self.kinematic], int)
        # joint couplings q1 = poly(q2) (MoBL-ARMS rhythm, shoulder1_r2 = -elv_angle)
        self.couplings = []
        for e in range(model.neq):
            if model.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT and model.eq_obj2id[e] >= 0:
                j1, j2 = model.eq_obj1id[e], model.eq_obj2id[e]
                self.couplings.append((model.jnt_qposadr[j1], model.jnt_dofadr[j1], model.jnt_qposadr[j2],
                                       model.jnt_dofadr[j2], model.eq_data[e, :5].copy()))
        self.nstate = mujoco.mj_stateSize(model, _FULL)
        self.steps_per_s = 1.0 / model.opt.timestep
        self.datas = []

    def data(self, n):
        while len(self.datas) < max(n, 1):
            self.datas.append(mujoco.MjData(self.model))
        return self.datas[:max(n, 1)]


_INFOS = []


def info(model):
    """Cached :class:`Info` of ``model``."""
    for m, inf in _INFOS:
        if m is model:
            return inf
    inf = Info(model)
    _INFOS.append((model, inf))
    del _INFOS[:-8]
    return inf


def steps_per_sample(model, rate_hz):
    return R.steps_per_sample(model, rate_hz, what="myoarm simulation")


def _check_excitations(inf, u):
    u = np.asarray(u, dtype=float)
    if u.ndim != 3 or u.shape[2] != len(inf.muscles) or u.shape[1] < 2:
        raise SynergistError(f"myoarm simulation: excitations of shape {u.shape[1:]} are not T x "
                             f"{len(inf.muscles)} (the model's muscles) with T >= 2")
    if not np.all(np.isfinite(u)):
        raise SynergistError("myoarm simulation: excitations hold NaN or infinite values")
    if u.min() < -1e-6 or u.max() > 1 + 1e-6:
        raise SynergistError(f"myoarm simulation: excitations span [{u.min():.4g}, {u.max():.4g}], outside [0, 1]")
    return np.clip(u, 0.0, 1.0)


def initial_state(model, q0=None, qd0=None, act0=None, base=None, nbatch=1, data=None):
    """Full-physics states (B x nstate): the reset state with the arm DoF at ``q0`` (7,) rad
    (clipped into the joint ranges; default the model's rest pose, 0) and rates ``qd0``
    (7,) rad/s, the coupled joints on their constraints, activations ``act0`` (B x muscles)
    and the base at the start of ``base`` (a :class:`base.BaseTrajectory`) or at rest. ``data``:
    the MjData to pose (default the model's first; another thread's own where throws run side by side)."""
    inf = info(model)
    data = inf.data(1)[0] if data is None else data
    mujoco.mj_resetData(model, data)
    q0 = np.zeros(len(Sp.DOFS)) if q0 is None else np.asarray(q0, dtype=float)
    qd0 = np.zeros(len(Sp.DOFS)) if qd0 is None else np.asarray(qd0, dtype=float)
    if q0.shape != (len(Sp.DOFS),) or qd0.shape != (len(Sp.DOFS),) or not (
            np.all(np.isfinite(q0)) and np.all(np.isfinite(qd0))):
        raise SynergistError(f"myoarm simulation: q0 {q0.shape} / qd0 {qd0.shape} must hold 7 finite "
                             "angles (rad, rad/s)")
    data.qpos[inf.qadr] = np.clip(q0, inf.range[:, 0], inf.range[:, 1])
    data.qvel[inf.vadr] = qd0
    for _ in range(3):  # chains of couplings settle in a few passes
        for qa1, va1, qa2, va2, c in inf.couplings:
            x = data.qpos[qa2]
            data.qpos[qa1] = c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * c[4])))
            data.qvel[va1] = (c[1] + x * (2 * c[2] + x * (3 * c[3] + x * 4 * c[4]))) * data.qvel[va2]
    if base is not None:
        if not inf.has_base:
            raise SynergistError("myoarm simulation: a trunk trajectory was given but the model has no base "
                                 "(build it with Options(base=True))")
        if base.qpos.shape[1] != len(inf.base_act):
            raise SynergistError(f"myoarm simulation: the trunk trajectory has {base.qpos.shape[1]} columns, the "
                                 f"model prescribes {len(inf.base_act)} (6 base + kinematic {list(inf.kinematic)})")
        data.qpos[inf.base_qadr] = base.qpos[0]
        data.qvel[inf.base_vadr] = base.qvel[0]
    state = np.empty((nbatch, inf.nstate))
    mujoco.mj_getState(model, data, state[0], _FULL)
    state[:] = state[0]
    if act0 is not None:
        state[:, 1 + model.nq + model.nv + inf.act_adr] = act0
    return state


def controls(model, u, base=None, rate_hz=100.0):
    """Per-physics-step controls (B x (T-1) n_sub x nu) from excitations u (B x T x muscles)
    held over each sample, and the base's controls from ``base`` (or holding it at rest)."""
    inf = info(model)
    n_sub = steps_per_sample(model, rate_hz)
    B, T = u.shape[:2]
    full = np.zeros((B, T - 1, model.nu))
    full[:, :, inf.muscles] = u[:, :-1]
    full = np.repeat(full, n_sub, axis=1)
    if base is not None:
        if base.n_frames != T or abs(base.rate_hz - rate_hz) > 1e-9:
            raise SynergistError(f"myoarm simulation: the trunk trajectory has {base.n_frames} frames at "
                                 f"{base.rate_hz:g} Hz, the excitations {T} at {rate_hz:g} Hz")
        full[:, :, inf.base_act] = base.controls(n_sub, model.opt.timestep)[None]
    return full


def _prepare(model, u, rate_hz, q0, qd0, base, data=None):
    """(info, excitations checked, steps per sample, per-step controls, initial states) of :func:`run`."""
    inf = info(model)
    if base is None and inf.kinematic:
        raise SynergistError(f"myoarm simulation: the DoF {', '.join(inf.kinematic)} are prescribed: give their "
                             "trajectory with the trunk's (sim.myoarm.targets.prescribed)")
    if base is not None and inf.has_base and base.qpos.shape[1] != len(inf.base_act):
        raise SynergistError(f"myoarm simulation: the trunk trajectory has {base.qpos.shape[1]} columns, the "
                             f"model prescribes {len(inf.base_act)} (6 base + kinematic {list(inf.kinematic)})")
    u = _check_excitations(inf, u)
    n_sub = steps_per_sample(model, rate_hz)
    ctrl = controls(model, u, base, rate_hz)
    state0 = initial_state(model, q0, qd0, u[:, 0], base, u.shape[0], data)
    return inf, u, n_sub, ctrl, state0


def run_resumable(model, u, rate_hz=100.0, q0=None, qd0=None, base=None, previous=None, data=None, until=None):
    """One throw of excitations ``u`` (T x muscles) as :func:`run` with ``full_state``, kept as a
    ``sim.resume.Run`` (states T x nstate at the samples, checkpoints): with ``previous`` (the
    last call's Run) only the samples from the last checkpoint before the first changed
    excitation are re-simulated; the states equal a full :func:`run` exactly. ``data``: the
    MjData to step (default the model's first; one per thread when throws run side by side).
    ``until``: stop at the first checkpoint at or after that sample (``resume.resume``)."""
    from .. import resume

    u = np.asarray(u, dtype=float)
    if u.ndim != 2:
        raise SynergistError(f"myoarm simulation: excitations of shape {u.shape} are not T x muscles")
    data = info(model).data(1)[0] if data is None else data
    inf, u, n_sub, ctrl, state0 = _prepare(model, u[None], rate_hz, q0, qd0, base, data)
    return resume.resume(model, data, previous, state0[0], ctrl[0], n_sub, until)


def run(model, u, rate_hz=100.0, q0=None, qd0=None, base=None, threads=2, models=None, full_state=False):
    """Roll out excitations ``u`` (B x T x muscles) in [0, 1]. Returns (q (B x T x 7) rad,
    act (B x T x muscles), seconds) or, with ``full_state``, the states (B x T x nstate) at
    the samples instead of q."""
    inf, u, n_sub, ctrl, state0 = _prepare(model, u, rate_hz, q0, qd0, base)
    B, T = u.shape[:2]
    nstep = (T - 1) * n_sub
    out = np.empty((B, nstep, inf.nstate))
    nthread = threads if B > 1 else 0
    pool = R.rollout_pool(nthread)
    start = time.perf_counter()
    pool.rollout(models if models is not None else [model] * B, inf.data(max(nthread, 1)), state0, ctrl,
                 nstep=nstep, state=out, skip_checks=True,
                 chunk_size=max(1, B // (2 * max(nthread, 1))) if B > 1 else None)
    seconds = time.perf_counter() - start
    idx = np.arange(1, T) * n_sub - 1
    states = np.concatenate([state0[:, None], out[:, idx]], axis=1)
    act = states[:, :, 1 + model.nq + model.nv + inf.act_adr]
    if full_state:
        return states, act, seconds
    return states[:, :, 1 + inf.qadr], act, seconds


def simulate(model, u, rate_hz=100.0, q0=None, qd0=None, base=None):
    """One throw: excitations ``u`` (T x muscles, the order of ``info(model).muscle_names``)
    in [0, 1] at ``rate_hz`` (Hz); ``q0``/``qd0`` (7,) rad, rad/s; ``base`` the trunk's
    :class:`base.BaseTrajectory` (same frames) or None. Returns :data:`SimResult`."""
    u = np.asarray(u, dtype=float)
    if u.ndim != 2:
        raise SynergistError(f"myoarm simulation: excitations of shape {u.shape} are not T x muscles")
    q, act, seconds = run(model, u[None], rate_hz, q0, qd0, base, threads=0)
    return SimResult(np.arange(u.shape[0]) / rate_hz, q[0], seconds, act[0])


def simulate_batch(model, u, rate_hz=100.0, q0=None, qd0=None, base=None, threads=2, models=None):
    """B throws at once: ``u`` (B x T x muscles) -> q (B x T x 7) rad. ``models``: B compiled
    variants of ``model`` (same sizes, e.g. adapted muscle parameters), one per throw."""
    u = np.asarray(u, dtype=float)
    if u.ndim != 3:
        raise SynergistError(f"myoarm simulation: batch of shape {u.shape} is not B x T x muscles")
    if models is not None and len(models) != u.shape[0]:
        raise SynergistError(f"myoarm simulation: {len(models)} models for a batch of {u.shape[0]}")
    if not isinstance(threads, int) or threads < 1:
        raise SynergistError(f"myoarm simulation: threads = {threads!r} must be a positive integer")
    return run(model, u, rate_hz, q0, qd0, base, threads, models)[0]


def r2(q_sim, q_target, dofs=Sp.DOFS):
    """r^2 per DoF of (T x 7) angles: ``analysis.metrics.r2`` (SS_tot about the target's mean; a
    DoF whose target is constant, e.g. clipped at a joint limit, gets 1.0 when matched exactly,
    else 0.0)."""
    a, b = np.asarray(q_sim, dtype=float), np.asarray(q_target, dtype=float)
    if a.shape != b.shape or a.ndim != 2 or a.shape[1] != len(dofs):
        raise SynergistError(f"r2: simulated {a.shape} and target {b.shape} angles must both be T x {len(dofs)}")
    return metrics.r2_columns(a, b, list(dofs))
