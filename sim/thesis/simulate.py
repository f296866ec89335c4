"""Forward simulation of the arm model: synergies -> excitations -> joint angles (bpy-free).

Excitations are sampled at ``rate_hz`` (the 100 Hz mocap rate) and held (zero-order hold)
over the model's 1 ms physics steps; the joint angles come back at the same sample times
t_k = k / rate_hz, k = 0..T-1 (q[0] is the initial pose, so T samples need (T-1) * steps
per sample physics steps). All stepping runs inside ``mujoco.rollout`` (C++), with
persistent ``Rollout`` objects (thread pools) and one ``MjData`` per thread, reused
(cached per model: do not simulate one model from two Python threads at once).

The moving trunk (a model built with ``settings.base``, ``sim/thesis/model.py``): a
``sim.base.BaseTrajectory`` (T x 6 base joint positions, rates and accelerations at
``rate_hz``) gives the base actuators' controls at every physics step and the base's
initial pose and rates; without one the base stays at rest. The outputs stay the three
hinges (relative to the thorax); :func:`states` / :func:`base_positions` give the rest.
"""

import time

import mujoco
import mujoco.rollout
import numpy as np

from ...analysis import metrics
from ...errors import SynergistError
from .. import base as B
from ..results import SimResult  # noqa: F401  (the one result of both arms)
from ..rollout import rollout_pool, steps_per_sample  # noqa: F401  (generic to both arms)
from .description import DOFS, MUSCLES

_INFO = []  # [(model, info)] small cache of per-model metadata and MjData pools


def model_info(model):
    """Per-model indices: qpos/qvel/act addresses of the DoFs, muscle and servo actuators."""
    for m, info in _INFO:
        if m is model:
            return info
    jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in DOFS]
    aid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in MUSCLES]
    if min(jid) < 0 or min(aid) < 0:
        raise SynergistError("arm model: it lacks the joints shoulder, elbow, wrist or the muscles m1..m6")
    servos = {}  # name -> (position actuator, qpos address, velocity actuator)
    for a in range(model.nu):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or ""
        if name.startswith("kin_"):
            j = model.actuator_trnid[a, 0]
            av = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "kinv_" + name[4:])
            servos[name[4:]] = (a, int(model.jnt_qposadr[j]), av)
    nstate = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    base = None  # the moving trunk's joints (sim/base.py), if the model has them
    bj = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in B.BASE_DOFS]
    if min(bj) >= 0:
        base = {"qadr": np.array([model.jnt_qposadr[j] for j in bj]),
                "vadr": np.array([model.jnt_dofadr[j] for j in bj]),
                "act": np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in B.BASE_DOFS])}
        if base["act"].min() < 0:
            raise SynergistError("arm model: its base joints lack the base actuators base_tx..base_ry")
    # offsets inside the FULLPHYSICS state: time, qpos, qvel, act, ...
    info = {"qadr": np.array([model.jnt_qposadr[j] for j in jid]) + 1,
            "vadr": np.array([model.jnt_dofadr[j] for j in jid]),
            "act_state": 1 + model.nq + model.nv + np.array([model.actuator_actadr[a] for a in aid]),
            "muscles": np.array(aid), "servos": servos, "nstate": nstate, "base": base,
            "steps_per_s": 1.0 / model.opt.timestep, "datas": []}
    _INFO.append((model, info))
    del _INFO[:-16]  # keep the cache small
    return info


def _datas(model, info, n):
    while len(info["datas"]) < max(n, 1):
        info["datas"].append(mujoco.MjData(model))
    return info["datas"][:max(n, 1)]


def activations_from_synergies(W, C):
    """Muscle excitations a (T x 6) in [0, 1] from synergies W (6 x N, or T x 6 x N
    time-varying) and coefficients C (N x T): a(t) = W(t) c(t), clipped to [0, 1]."""
    W, C = np.asarray(W, dtype=float), np.asarray(C, dtype=float)
    if C.ndim != 2:
        raise SynergistError(f"synergy coefficients C: shape {C.shape} is not N x T")
    if W.ndim == 2 and W.shape == (len(MUSCLES), C.shape[0]):
        a = (W @ C).T
    elif W.ndim == 3 and W.shape == (C.shape[1], len(MUSCLES), C.shape[0]):
        a = np.einsum("tmn,nt->tm", W, C)
    else:
        raise SynergistError(f"synergy weights W: shape {W.shape} does not match C {C.shape} "
                             f"(expected {len(MUSCLES)} x {C.shape[0]} or {C.shape[1]} x {len(MUSCLES)} x {C.shape[0]})")
    if not np.all(np.isfinite(a)):
        raise SynergistError("synergies: W or C holds NaN or infinite values")
    return np.clip(a, 0.0, 1.0)





def _controls(model, info, ctrl, n_sub, kinematic, nbatch, rate_hz, base=None):
    """(B x T x 6) excitations (+ servo trajectories, + the trunk's trajectory) -> controls
    (B x (T-1) n_sub x nu) per physics step, and the servo joints' initial {qpos address:
    (angle (B,), rate (B,))}."""
    ctrl = np.asarray(ctrl, dtype=float)
    if ctrl.ndim != 3 or ctrl.shape[2] != len(MUSCLES) or ctrl.shape[1] < 2:
        raise SynergistError(f"simulation: excitations of shape {ctrl.shape[1:]} are not T x 6 with T >= 2")
    if not np.all(np.isfinite(ctrl)):
        raise SynergistError("simulation: excitations hold NaN or infinite values")
    if ctrl.min() < -1e-6 or ctrl.max() > 1 + 1e-6:
        raise SynergistError(f"simulation: excitations span [{ctrl.min():.4g}, {ctrl.max():.4g}], outside [0, 1]")
    T = ctrl.shape[1]
    full = np.zeros((nbatch, T - 1, model.nu))
    full[:, :, info["muscles"]] = np.clip(ctrl[:, :-1], 0.0, 1.0)  # zero-order hold
    full = np.repeat(full, n_sub, axis=1)
    kinematic = kinematic or {}
    missing = set(info["servos"]) - set(kinematic)
    if missing:
        raise SynergistError(f"simulation: no trajectory for the kinematic DoF(s) {', '.join(sorted(missing))}")
    start = {}
    if kinematic:
        # servo targets: a cubic spline through the samples gives the angle (rad) and rate
        # (rad/s) at the end of each physics step
        from scipy.interpolate import CubicSpline

        t_step = np.arange(1, (T - 1) * n_sub + 1) / n_sub  # in sample periods
        for name, traj in kinematic.items():
            if name not in info["servos"]:
                raise SynergistError(f"simulation: the model has no kinematic DoF {name!r}")
            traj = np.asarray(traj, dtype=float)
            if traj.shape[-1] != T or traj.ndim > 2 or not np.all(np.isfinite(traj)):
                raise SynergistError(f"simulation: trajectory of kinematic DoF {name!r} has shape {traj.shape}, "
                                     f"not ({T},) or (B, {T}) finite rad")
            a_pos, qadr, a_vel = info["servos"][name]
            spline = CubicSpline(np.arange(T), np.broadcast_to(traj, (nbatch, T)), axis=1)
            full[:, :, a_pos] = spline(t_step)
            full[:, :, a_vel] = spline(t_step, 1) * rate_hz
            start[qadr] = (spline(0.0), spline(0.0, 1) * rate_hz)
    if base is not None:
        _check_base(info, base, T, rate_hz)
        full[:, :, info["base"]["act"]] = base.controls(n_sub, model.opt.timestep)[None]
    return full, start


def _check_base(info, base, T, rate_hz):
    if info["base"] is None:
        raise SynergistError("simulation: a trunk trajectory was given but the arm model has a fixed trunk "
                             "(build it with settings.base = true: description.with_base)")
    if not isinstance(base, B.BaseTrajectory):
        raise SynergistError(f"simulation: the trunk {type(base).__name__} is not a sim.base.BaseTrajectory")
    base.check(T, rate_hz)


def _initial_state(model, info, q0, qd0, act0, servo_start, nbatch, base=None):
    data = _datas(model, info, 1)[0]
    mujoco.mj_resetData(model, data)
    q0 = model.key_qpos[0, info["qadr"] - 1] if q0 is None and model.nkey else q0
    q0 = np.zeros(3) if q0 is None else np.asarray(q0, dtype=float)
    qd0 = np.zeros(3) if qd0 is None else np.asarray(qd0, dtype=float)
    if q0.shape[-1] != 3 or qd0.shape[-1] != 3 or not (np.all(np.isfinite(q0)) and np.all(np.isfinite(qd0))):
        raise SynergistError(f"simulation: q0 {q0.shape} / qd0 {qd0.shape} must hold 3 finite angles (rad, rad/s)")
    state = np.empty((nbatch, info["nstate"]))
    mujoco.mj_getState(model, data, state[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    state[:] = state[0]
    state[:, info["qadr"]] = q0
    state[:, 1 + model.nq + info["vadr"]] = qd0
    state[:, info["act_state"]] = act0
    for qadr, (angle, rate) in servo_start.items():
        j = np.flatnonzero(model.jnt_qposadr == qadr)[0]
        state[:, 1 + qadr] = angle
        state[:, 1 + model.nq + model.jnt_dofadr[j]] = rate
    if base is not None:  # the trunk starts where (and as fast as) its trajectory does
        state[:, 1 + info["base"]["qadr"]] = base.qpos[0]
        state[:, 1 + model.nq + info["base"]["vadr"]] = base.qvel[0]
    return state


def _run(model, ctrl_b, rate_hz, q0, qd0, threads, kinematic, models=None, base=None, full_state=False):
    info = model_info(model)
    n_sub = steps_per_sample(model, rate_hz)
    B, T = ctrl_b.shape[0], ctrl_b.shape[1]
    controls, servo_start = _controls(model, info, ctrl_b, n_sub, kinematic, B, rate_hz, base)
    act0 = np.clip(ctrl_b[:, 0, :], 0.0, 1.0)  # start with settled activations
    state0 = _initial_state(model, info, q0, qd0, act0, servo_start, B, base)
    nstep = (T - 1) * n_sub
    out = np.empty((B, nstep, info["nstate"]))
    sens = np.empty((B, nstep, model.nsensordata))
    pool = rollout_pool(threads if B > 1 else 0)
    datas = _datas(model, info, threads if B > 1 else 1)
    start = time.perf_counter()
    pool.rollout(models if models is not None else [model] * B, datas, state0, controls,
                 nstep=nstep, state=out, sensordata=sens, skip_checks=True,
                 initial_warmstart=None, chunk_size=max(1, B // (2 * max(threads, 1))) if B > 1 else None)
    seconds = time.perf_counter() - start
    idx = np.arange(1, T) * n_sub - 1
    if full_state:
        return np.concatenate([state0[:, None], out[:, idx]], axis=1), seconds
    q = np.concatenate([state0[:, None, info["qadr"]], out[:, idx][:, :, info["qadr"]]], axis=1)
    act = np.concatenate([state0[:, None, info["act_state"]], out[:, idx][:, :, info["act_state"]]], axis=1)
    return q, act, seconds


def simulate(model, ctrl, rate_hz=100.0, q0=None, qd0=None, kinematic=None, base=None):
    """Simulate one throw. ``ctrl`` (T x 6) muscle excitations in [0, 1] sampled at ``rate_hz``
    (Hz), held over the physics steps; ``q0`` / ``qd0`` (3,) initial shoulder, elbow, wrist
    angles (rad) / rates (rad/s) relative to the trunk, default the model's first keyframe
    (the description's q0_rad) / 0; ``kinematic`` {name: (T,) rad} trajectories of the
    model's kinematic DoFs; ``base`` the trunk's ``sim.base.BaseTrajectory`` (T frames at
    ``rate_hz``; only for a model with a moving trunk, ``settings.base``; None: at rest).
    Activations start settled at ctrl[0]. Returns a :data:`SimResult`."""
    ctrl = np.asarray(ctrl, dtype=float)
    if ctrl.ndim != 2:
        raise SynergistError(f"simulation: excitations of shape {ctrl.shape} are not T x 6")
    q, act, seconds = _run(model, ctrl[None], rate_hz, q0, qd0, 0, kinematic, base=base)
    t = np.arange(ctrl.shape[0]) / rate_hz
    return SimResult(t, q[0], seconds, act[0])


def simulate_batch(model, ctrl_batch, rate_hz=100.0, q0=None, qd0=None, threads=2, kinematic=None, models=None,
                   base=None):
    """Simulate B throws in parallel: ``ctrl_batch`` (B x T x 6) -> joint angles (B x T x 3) rad.

    Uses a persistent ``mujoco.rollout.Rollout(nthread=threads)`` and one MjData per thread.
    ``q0``/``qd0`` (3,) or (B x 3); ``models`` optionally B compiled variants of ``model``
    (same sizes, e.g. other muscle parameters) to roll out one each; ``base`` one trunk
    trajectory shared by the B throws (as :func:`simulate`).
    """
    ctrl_batch = np.asarray(ctrl_batch, dtype=float)
    if ctrl_batch.ndim != 3:
        raise SynergistError(f"simulation: batch of shape {ctrl_batch.shape} is not B x T x 6")
    if models is not None and len(models) != ctrl_batch.shape[0]:
        raise SynergistError(f"simulation: {len(models)} models for a batch of {ctrl_batch.shape[0]}")
    if models is not None and any((m.nq, m.nv, m.nu, m.na) != (model.nq, model.nv, model.nu, model.na)
                                  for m in models):
        raise SynergistError("simulation: the batch's models differ in size from the model (a fixed-trunk "
                             "variant for a model on a moving trunk, or the reverse?)")
    if not isinstance(threads, int) or threads < 1:
        raise SynergistError(f"simulation: threads = {threads!r} must be a positive integer")
    q, _, _ = _run(model, ctrl_batch, rate_hz, q0, qd0, threads, kinematic, models, base)
    return q


def states(model, ctrl, rate_hz=100.0, q0=None, qd0=None, kinematic=None, base=None):
    """The full-physics states (T x nstate: time, qpos, qvel, act, ...) at the sample times of
    the throw :func:`simulate` would give for the same arguments."""
    ctrl = np.asarray(ctrl, dtype=float)
    if ctrl.ndim != 2:
        raise SynergistError(f"simulation: excitations of shape {ctrl.shape} are not T x 6")
    st, _ = _run(model, ctrl[None], rate_hz, q0, qd0, 0, kinematic, base=base, full_state=True)
    return st[0]


def states_resumable(model, ctrl, rate_hz=100.0, q0=None, qd0=None, kinematic=None, base=None, previous=None):
    """:func:`states` kept as a ``sim.resume.Run`` (states T x nstate at the samples, checkpoints):
    with ``previous`` (the last call's Run) only the samples from the last checkpoint before the
    first changed control are re-simulated; the states equal :func:`states` exactly."""
    from .. import resume

    ctrl = np.asarray(ctrl, dtype=float)
    if ctrl.ndim != 2:
        raise SynergistError(f"simulation: excitations of shape {ctrl.shape} are not T x 6")
    info = model_info(model)
    n_sub = steps_per_sample(model, rate_hz)
    controls, servo_start = _controls(model, info, ctrl[None], n_sub, kinematic, 1, rate_hz, base)
    state0 = _initial_state(model, info, q0, qd0, np.clip(ctrl[None, 0], 0.0, 1.0), servo_start, 1, base)
    return resume.resume(model, _datas(model, info, 1)[0], previous, state0[0], controls[0], n_sub)


def base_positions(model, states_):
    """The trunk's base joint positions (T x 6: m, m, m, rad, rad, rad; ``sim.base.BASE_DOFS``)
    inside states from :func:`states`."""
    info = model_info(model)
    if info["base"] is None:
        raise SynergistError("simulation: the arm model has a fixed trunk (no base joints)")
    return np.asarray(states_)[..., 1 + info["base"]["qadr"]]


def r2(q_sim, q_target):
    """r^2 per DoF, 1 - SS_err / SS_tot with SS_tot about the target's mean (Eq 2.12 as r^2;
    ``analysis.metrics.r2``, whose documented value for a constant target DoF is 1.0 when
    matched exactly, else 0.0).

    ``q_sim``, ``q_target``: (T x 3) rad. Returns {"shoulder": .., "elbow": .., "wrist": ..}.
    """
    a, b = np.asarray(q_sim, dtype=float), np.asarray(q_target, dtype=float)
    if a.shape != b.shape or a.ndim != 2 or a.shape[1] != len(DOFS):
        raise SynergistError(f"r2: simulated {a.shape} and target {b.shape} angles must both be T x 3")
    return metrics.r2_columns(a, b, DOFS)


def equilibrium(model, act, q_guess=None, settle_s=3.0):
    """Stable static pose (3,) rad where the activations ``act`` (6,) hold the arm still
    against gravity and the passive muscle forces (qacc = 0 at qvel = 0).

    Settles a heavily damped copy of ``model`` for ``settle_s`` s from ``q_guess`` (default:
    the model's keyframe), then polishes the pose with scipy.optimize.root on qacc(q).
    Raises SynergistError if no such pose is found.
    """
    import copy

    from scipy import optimize

    info = model_info(model)
    act = np.clip(np.asarray(act, dtype=float), 0.0, 1.0)
    damped = copy.copy(model)
    damped.dof_damping[:] = 5.0  # N m s/rad: overdamped settling
    data = mujoco.MjData(damped)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(damped, data, 0)
    if q_guess is not None:
        data.qpos[info["qadr"] - 1] = q_guess
    for a_pos, qadr, _ in info["servos"].values():
        data.ctrl[a_pos] = data.qpos[qadr]
    data.ctrl[info["muscles"]] = act
    data.act[model.actuator_actadr[info["muscles"]]] = act
    for _ in range(int(settle_s / model.opt.timestep)):
        mujoco.mj_step(damped, data)

    def qacc(q):
        data.qpos[info["qadr"] - 1] = q
        data.qvel[:] = 0.0
        data.act[model.actuator_actadr[info["muscles"]]] = act
        mujoco.mj_forward(damped, data)
        return data.qacc[info["vadr"]].copy()

    sol = optimize.root(qacc, data.qpos[info["qadr"] - 1].copy(), method="hybr", tol=1e-12)
    if not sol.success or not np.max(np.abs(qacc(sol.x))) < 1e-6:
        raise SynergistError(f"simulation: no static pose found for activations {np.round(act, 3).tolist()} ({sol.message})")
    return sol.x
