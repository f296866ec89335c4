"""MyoArm behind ``sim.arm.Arm`` (bpy-free): myo-sim's MoBL-ARMS right arm (``spec.py``), its 7
arm DoF (``spec.DOFS``) and published muscles, the trunk following a recorded thorax
(``base.py``), EMG channels mapped onto its muscles (``muscle_map.py``).

The default build is ``defaults.MYOARM_BUILD`` (every entry point reads it); the motion
pipeline's (``motion-synergies --model myoarm``) is that with ``defaults.MYOARM_MOTION`` over it.
"""

import numpy as np

from ...errors import SynergistError
from ..base import for_frames


def motion_build(kinematic=None):
    """The build options of the motion pipeline: ``defaults.MYOARM_BUILD`` with
    ``defaults.MYOARM_MOTION`` over it; ``kinematic`` (DoF names) replaces its prescribed DoF."""
    from ... import defaults

    out = {**defaults.MYOARM_BUILD, **defaults.MYOARM_MOTION}
    if kinematic is not None:
        out["kinematic"] = tuple(kinematic)
    return out


class MyoArm:
    """MyoArm as one object. ``model`` a compiled MyoArm (``spec.build``), ``options`` the
    build's fields (``spec.Options``), ``removed`` what the build took out. Build one with
    :meth:`build` (``sim.arm.load_arm("myoarm", **options)``)."""

    kind = "myoarm"
    default_rule = "vaf"            # model-order rule of the motion pipeline (workflows.motion_synergies)
    # the body at the hand: 2proxph_r's origin is the index finger's MCP joint, the head of the 2nd
    # metacarpal, where Plug-in Gait puts its hand marker FIN (the shared pitches' hand marker); the ball
    # leaves from there in Throw to Target and direct, and the physics block compares its speed with FIN's
    hand_point = "2proxph_r"
    desc = None

    def __init__(self, model, options=None, removed=None):
        from . import simulate as MS
        from . import spec as Sp

        self.model = model
        self.dofs = tuple(Sp.DOFS)
        self.muscles = tuple(MS.info(model).muscle_names)
        self.options = dict(options or {})
        self.removed = dict(removed or {})
        self._data = None

    @classmethod
    def build(cls, **options):
        """``options``: fields of ``sim.myoarm.spec.Options`` (lock_fingers, hand_muscles,
        contacts, girdle, base, timestep_s s, kinematic) over MyoArm's one default build,
        ``defaults.MYOARM_BUILD``."""
        from ... import defaults

        return cls.from_spec(**{**defaults.MYOARM_BUILD, **options})

    @classmethod
    def from_spec(cls, **options):
        """``options`` over ``sim.myoarm.spec.Options``'s own defaults (coupled girdle, wrist
        muscles, 2 ms); :meth:`build` starts from ``defaults.MYOARM_BUILD`` instead."""
        from dataclasses import asdict

        from . import spec as Sp

        try:
            opts = Sp.Options(**options)
        except TypeError as exc:
            raise SynergistError(f"myoarm: {exc}") from None
        model, removed = Sp.build(opts)
        return cls(model, asdict(opts), removed)

    @classmethod
    def for_synergies(cls, syn, synergies_path, desc_path=None):
        """(arm, None) for synergies JSON ``syn`` made by ``motion-synergies --model myoarm``:
        the build written beside them (``settings.build``: the motion build with its prescribed DoF and
        fitted strength), else the motion build (:func:`motion_build`) with the prescribed DoF of its settings."""
        settings = syn.get("settings") or {}
        build = settings.get("build")
        if isinstance(build, dict):
            opts = dict(build)
            if "kinematic" in opts:
                opts["kinematic"] = tuple(opts["kinematic"])
            if "strength" in opts and isinstance(opts["strength"], dict):
                opts["strength"] = tuple(sorted(opts["strength"].items()))
            return cls.from_spec(**opts), None
        return cls.build(**motion_build(settings.get("prescribed"))), None

    @property
    def info(self):
        from . import simulate as MS

        return MS.info(self.model)

    # --- Arm ---------------------------------------------------------------------------------------
    def excitations(self, W, C, channels=None, mapping=None):
        """Excitations (T x muscles) in [0, 1]: through ``mapping`` (a ``MuscleMap``), or the
        map of ``channels`` (W's row names, :meth:`muscle_map`), else W's rows are the model's
        muscles (a = W c)."""
        if mapping is None and channels is not None:
            mapping = self.muscle_map(channels)
        if mapping is not None:
            return mapping.excitations(W, C)
        return np.clip((np.asarray(W, dtype=float) @ np.asarray(C, dtype=float)).T, 0.0, 1.0)

    def rows(self, W, names, where="synergies"):
        """W's rows (named by MyoArm muscles) in the model's muscle order."""
        names = list(names)
        if sorted(names) != sorted(self.muscles):
            raise SynergistError(f"{where}: its muscles are not those of MyoArm's motion build "
                                 "(make it with motion-synergies --model myoarm)")
        return np.asarray(W)[[names.index(m) for m in self.muscles]]

    def linear_rollout(self, rate_hz=100.0, q0=None, qd0=None, base=None, threads=2):
        """None: no tangent-linear rollout for MyoArm (``sim/direct.py`` then uses finite
        differences of batched rollouts)."""
        return None

    def rollout(self, U, rate_hz=100.0, q0=None, qd0=None, base=None, threads=2):
        """Excitations ``U`` (B x T x muscles, or T x muscles) in [0, 1] at ``rate_hz`` (Hz) from
        ``q0`` (7,) rad / ``qd0`` (7,) rad/s -> full-physics states (B x T x nstate, or T x
        nstate); ``base`` the trunk's trajectory (at least T frames; the first T are used)."""
        from . import simulate as MS

        U = np.asarray(U, dtype=float)
        one = U.ndim == 2
        U = U[None] if one else U
        base = for_frames(base, U.shape[1], "myoarm")  # e.g. the throw up to release only
        states, _, _ = MS.run(self.model, U, rate_hz, q0, qd0, base, threads=int(threads), full_state=True)
        return states[0] if one else states

    def controls(self, U, rate_hz=100.0, q0=None, qd0=None, base=None):
        """What :meth:`rollout` rolls out for ``U`` (B x T x muscles): ``sim.resume.Steps``
        (per-physics-step controls (B x (T-1) n_sub x nu), initial full-physics states (B x
        nstate), n_sub, the model)."""
        from ..resume import Steps
        from . import simulate as MS

        U = np.asarray(U, dtype=float)
        base = for_frames(base, U.shape[1], "myoarm")  # e.g. the throw up to release only
        _, _, n_sub, ctrl, state0 = MS._prepare(self.model, U, rate_hz, q0, qd0, base)
        return Steps(ctrl, state0, n_sub, self.model)

    def angles(self, states):
        """The 7 arm coordinates (... x 7) rad of ``states`` (``spec.DOFS``)."""
        return np.asarray(states)[..., 1 + self.info.qadr]

    def hand(self, states):
        """Hand point (:attr:`hand_point`, the 2nd metacarpal's head) position (... x 3) m and linear
        velocity (... x 3) m/s (world)."""
        import mujoco

        from ..hand import hand_kinematics

        body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, self.hand_point)
        if body < 0:
            raise SynergistError(f"myoarm: the model has no body {self.hand_point!r} at the hand")
        if self._data is None:
            self._data = mujoco.MjData(self.model)
        return hand_kinematics(self.model, self._data, body, states, mujoco.mjtObj.mjOBJ_BODY)

    def simulate(self, u, rate_hz=100.0, q0=None, qd0=None, base=None):
        """One throw; returns ``simulate.SimResult`` (t s, q (T x 7) rad, seconds, act)."""
        from . import simulate as MS

        return MS.simulate(self.model, u, rate_hz, q0, qd0, base)

    def simulate_batch(self, u, rate_hz=100.0, q0=None, qd0=None, base=None, threads=2, models=None):
        """B throws: u (B x T x muscles) -> q (B x T x 7) rad."""
        from . import simulate as MS

        return MS.simulate_batch(self.model, u, rate_hz, q0, qd0, base, threads, models)

    def trunk(self, ja, rate_hz=100.0, n_frames=None, cutoff_hz=10.0):
        """The trunk's ``sim.base.BaseTrajectory`` at ``rate_hz`` (Hz) from a ``JointAngles``
        (``analysis.angles``: thorax_origin_m, thorax_axes; a left arm is mirrored with it),
        ``n_frames`` samples from the recording's first (default: its length)."""
        from .. import base as SB
        from . import spec as Sp

        t = SB.sample_times(ja, rate_hz, n_frames)
        return SB.from_joint_angles(ja, t, Sp.base_point(self.model), Sp.THORAX_AXES0, cutoff_hz)


    def motion(self, path, rate_hz=200.0, cutoff_hz=10.0, side="auto"):
        """Targets from a C3D with markers: :func:`motion_targets` on this model (q (T x 7) rad,
        the trunk's trajectory, info); ``cutoff_hz`` (Hz) a second low-pass of the trunk and prescribed
        DoF (None: none; the markers are low-passed once, ``analysis.angles``)."""
        return motion_targets(self.model, path, rate_hz, cutoff_hz, side)

    def start(self, q, rate_hz, cutoff_hz=None):
        """(q0 (7,) rad, None) a throw of the motion ``q`` (T x 7) starts from: its first
        smoothed pose (``sim.inverse.derivatives``), from rest (as the motion synergies are made)."""
        from ..inverse import derivatives

        return derivatives(np.asarray(q, dtype=float), rate_hz, cutoff_hz)[0][0], None

    def inverse(self, q, rate_hz=100.0, base=None, cutoff_hz=None):
        """``sim.inverse.InverseResult`` of the motion ``q`` (T x 7) rad on the trunk ``base``
        (``motion.inverse_dynamics``)."""
        from . import motion

        return motion.inverse_dynamics(self.model, q, rate_hz, base=base, cutoff_hz=cutoff_hz)

    # --- adaptation and key optimisation (the room's own settings pass through ``kw``) ------------
    def identity_map(self):
        """A ``muscle_map.MuscleMap`` whose channels are the model's own muscles (W's rows)."""
        from . import muscle_map as MM

        names = list(self.muscles)
        return MM.MuscleMap(channels=names, muscles=tuple(names), source={m: ("channel", m) for m in names},
                            not_mapped={})

    def adapt(self, W, C, q_target, rate_hz=100.0, q0=None, base=None, mapping=None, **kw):
        """The bounded muscle-group scalings (``adapt.adapt``: weights, groups, reg, max_iter,
        threads, seed, frames, progress, cancel in ``kw``) so that W, C through ``mapping``
        (default: W's rows are the muscles) reproduce ``q_target`` (T x 7 rad) from ``q0``
        (rad) on the trunk ``base``. Returns ``adapt.AdaptResult``."""
        from . import adapt as MA

        return MA.adapt(self.model, self.excitations(W, C, mapping=mapping or self.identity_map()), q_target,
                        rate_hz, q0=q0, base=base, **kw)

    def key_problem(self, W, key_frames, key_values, target_idx, target_q, rate_hz=100.0, q0=None, base=None,
                    mapping=None, **kw):
        """``optimise.KeyProblem`` of the c_i keys for the targets ``target_q`` (rad) at the frames
        ``target_idx`` (``kw``: n_frames, weights, reg_orig, reg_effort, C_orig, threads, groups,
        cancel, c_max)."""
        from . import optimise as MO

        return MO.KeyProblem(self.model, mapping or self.identity_map(), W, key_frames, key_values, target_idx,
                             target_q, rate_hz, q0=q0, base=base, **kw)

    def optimise_keys(self, W, key_frames, key_values, target_idx, target_q, rate_hz=100.0, q0=None, base=None,
                      mapping=None, **kw):
        """``optimise.optimise_keys`` on this arm (``kw``: its settings: march, lookahead, weights,
        max_iter, ...). Returns ``optimise.OptResult``."""
        from . import optimise as MO

        return MO.optimise_keys(self.model, mapping or self.identity_map(), W, key_frames, key_values, target_idx,
                                target_q, rate_hz, q0=q0, base=base, **kw)

    def muscle_map(self, channels, settings=None):
        """``muscle_map.MuscleMap`` of EMG ``channels`` onto MyoArm's muscles."""
        from . import muscle_map as MM

        return MM.build(channels, self.muscles, settings)

    def published(self):
        """{muscle: {"F0_N", "l_o_m", "l_t_m"}} the published (unadapted) values (N, m)."""
        from . import adapt as MA

        return MA.published(self.model)

    def summary(self):
        """JSON-ready: model, dofs, muscles, options, removed, nq, nu, timestep_s (s)."""
        return {"model": self.kind, "dofs": list(self.dofs), "muscles": list(self.muscles),
                "options": dict(self.options), "removed": {k: dict(v) if isinstance(v, dict) else list(v)
                                                        for k, v in self.removed.items()},
                "nq": int(self.model.nq), "nu": int(self.model.nu), "timestep_s": float(self.model.opt.timestep)}


def motion_targets(model, path, rate_hz=200.0, cutoff_hz=10.0, side="auto"):
    """MyoArm's targets from a C3D with markers: (q (T x 7) rad in ``spec.DOFS`` at ``rate_hz``,
    gaps bridged linearly; the trunk's trajectory with ``model``'s prescribed DoF as columns
    6..; info dict: source, side, notes, release time s and frame). ``model`` a compiled MyoArm."""
    from pathlib import Path

    from ...analysis import angles
    from .. import base as B
    from . import simulate as MS
    from . import spec as Sp
    from . import targets as TG

    src = Path(path)
    if src.suffix.lower() != ".c3d":
        raise SynergistError(f"{path}: motion synergies on MyoArm read a C3D with markers (the trunk's pose "
                             "comes from them)")
    ja = angles.from_c3d(str(src), side=side)
    tg = TG.from_angles(ja, model, rate_hz=rate_hz, cutoff_hz=cutoff_hz)
    q = np.array(tg.q, dtype=float)
    k = np.arange(q.shape[0])
    for j, name in enumerate(Sp.DOFS):
        ok = np.isfinite(q[:, j])
        if ok.sum() < 2:
            raise SynergistError(f"{path}: MyoArm target {name} is defined on {int(ok.sum())} frames")
        q[:, j] = np.interp(k, k[ok], q[ok, j])
    base = tg.base if tg.base is not None else B.at_rest(q.shape[0], rate_hz)
    kin = list(getattr(MS.info(model), "kinematic", ()))
    if kin and base.qpos.shape[1] == len(B.BASE_DOFS):  # targets.from_angles appends them with a trunk
        base = TG.prescribed(base, q, kin, cutoff_hz=cutoff_hz)
    info = {"source": str(src), "side": tg.side, "rate_hz": float(rate_hz), "notes": list(tg.notes),
            "source_rate_hz": float(ja.rate_hz)}
    events = getattr(ja, "events", None) or {}
    t0 = float(ja.time_s[0]) if len(ja.time_s) else 0.0
    if "release_s" in events:
        info["release_s"] = float(events["release_s"]) - t0
        info["release_frame"] = int(round(info["release_s"] * float(rate_hz)))
    return q, base, info
