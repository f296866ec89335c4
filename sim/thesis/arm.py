"""The thesis arm behind ``sim.arm.Arm`` (bpy-free): three sagittal hinges (shoulder, elbow,
wrist flexion), six muscles m1..m6 on constant moment arms (``description.py``, ``model.py``).

Its trunk is fixed unless a ``base`` trajectory (``sim.base.BaseTrajectory``) is given: then
the same arm hanging from a moving thorax (``settings.base``, ``model.py``; built once, on
first use) rides on it, its three hinges relative to the thorax.
"""

import numpy as np

from ...errors import SynergistError
from ..base import for_frames


class ThesisArm:
    """The thesis's arm as one object. ``model`` a compiled arm (``model.build_model``),
    ``desc`` its description (default: ``description.default_description()``, used for the
    published values and the moving-trunk variant). Build one with :meth:`build`
    (``sim.arm.load_arm("thesis")``)."""

    kind = "thesis"
    default_rule = "slope"          # model-order rule of the motion pipeline (workflows.motion_synergies)
    hand_point = "hand_end"         # the site at the hand (3rd metacarpal end of the hand segment)

    def __init__(self, model, desc=None, options=None):
        from . import description as D

        self.model = model
        self.desc = desc
        self.dofs, self.muscles = tuple(D.DOFS), tuple(D.MUSCLES)
        self.options = dict(options or {})
        self.removed = {}
        self.base_model = None      # the arm on a moving trunk (built on use)
        self._datas = {}

    @classmethod
    def build(cls, desc=None, base=None, **options):
        """``desc`` the description (default ``description.default_description()``); ``base``
        True: build it on the moving trunk at once (``settings.base``)."""
        if options:
            raise SynergistError(f"thesis arm: unknown option(s) {', '.join(sorted(options))}")
        from . import description as D
        from . import model as Mo

        desc = desc if desc is not None else D.default_description()
        if base is not None:
            if not isinstance(base, bool):
                raise SynergistError(f"thesis arm: base = {base!r} must be true or false")
            desc = D.with_base(desc, base)
        return cls(Mo.build_model(desc), desc, options={"base": Mo.has_base(desc)})

    @classmethod
    def for_synergies(cls, syn, synergies_path, desc_path=None):
        """(arm, description path used or None) for synergies JSON ``syn``: the description
        ``desc_path``, else the ``arm.json`` that ``motion-synergies`` wrote beside them, else
        the default arm."""
        from pathlib import Path

        from ...analysis.json_file import read_json
        from . import description as D

        if desc_path is None and (Path(synergies_path).parent / "arm.json").exists():
            desc_path = Path(synergies_path).parent / "arm.json"
        desc = D.validate(read_json(desc_path, "arm description")) if desc_path else D.default_description()
        return cls.build(desc), desc_path

    # --- the model for a trunk -------------------------------------------------------------------
    def _desc(self):
        from . import description as D

        return self.desc if self.desc is not None else D.default_description()

    def model_for(self, base):
        """The compiled arm for ``base``: this model, or its moving-trunk variant."""
        from . import simulate as S

        if base is None or S.model_info(self.model)["base"] is not None:
            return self.model
        if self.base_model is None:
            from . import description as D
            from . import model as Mo

            self.base_model = Mo.build_model(D.with_base(self._desc()))
        return self.base_model


    def _model_of(self, states):
        """The compiled model whose full-physics state ``states`` (..., nstate) is."""
        from . import simulate as S

        n = np.shape(states)[-1]
        for m in (self.model, self.base_model):
            if m is not None and S.model_info(m)["nstate"] == n:
                return m
        raise SynergistError(f"thesis arm: states of width {n} are not this arm's")

    # --- Arm ---------------------------------------------------------------------------------------
    def excitations(self, W, C, channels=None, mapping=None):
        """Excitations (T x 6) in [0, 1]: a = W c with W (6 x N, rows m1..m6, or rows named
        by ``channels``: EMG names or m1..m6, reordered) and C (N x T); ``mapping`` a
        ``MuscleMap`` (``muscle_map``) instead."""
        if mapping is not None:
            return mapping.excitations(W, C)
        W = np.asarray(W, dtype=float)
        if channels is not None:
            W = self.rows(W, channels)
        return np.clip((W @ np.asarray(C, dtype=float)).T, 0.0, 1.0)

    def rows(self, W, names, where="synergies"):
        """W's rows (named by EMG names or m1..m6) in m1..m6 order: :func:`rows_for_muscles`."""
        return rows_for_muscles(W, names, where)

    def linear_rollout(self, rate_hz=100.0, q0=None, qd0=None, base=None, threads=2):
        """``sensitivity.ArmRollout`` (batched full-state rollouts and their linearisation, for
        tangent-linear Jacobians) of the arm for ``base``."""
        from .sensitivity import ArmRollout

        return ArmRollout(self.model_for(base), rate_hz, q0, qd0, threads, base=base)

    def rollout(self, U, rate_hz=100.0, q0=None, qd0=None, base=None, threads=2):
        """Excitations ``U`` (B x T x 6, or T x 6) in [0, 1] at ``rate_hz`` (Hz) from ``q0`` (3,)
        rad / ``qd0`` (3,) rad/s -> full-physics states (B x T x nstate, or T x nstate);
        ``base`` the trunk's trajectory (at least T frames; the first T are used)."""
        U = np.asarray(U, dtype=float)
        one = U.ndim == 2
        U = U[None] if one else U
        base = for_frames(base, U.shape[1], "thesis arm")  # e.g. the throw up to release only
        states = self.linear_rollout(rate_hz, q0, qd0, base, threads).run(U)
        return states[0] if one else states

    def controls(self, U, rate_hz=100.0, q0=None, qd0=None, base=None):
        """What :meth:`rollout` rolls out for ``U`` (B x T x 6): ``sim.resume.Steps`` (per-physics-step
        controls (B x (T-1) n_sub x nu), initial full-physics states (B x nstate), n_sub, the model)."""
        U = np.asarray(U, dtype=float)
        base = for_frames(base, U.shape[1], "thesis arm")  # e.g. the throw up to release only
        roll = self.linear_rollout(rate_hz, q0, qd0, base, 0)
        from ..resume import Steps

        ctrl, state0 = roll.step_controls(U)
        return Steps(ctrl, state0, roll.n_sub, roll.model)

    def angles(self, states):
        """Shoulder, elbow, wrist angles (... x 3) rad (relative to the trunk) of ``states``."""
        from . import simulate as S

        return np.asarray(states)[..., S.model_info(self._model_of(states))["qadr"]]

    def hand(self, states):
        """Hand position (... x 3) m and linear velocity (... x 3) m/s (world) at ``states``."""
        import mujoco

        from ..hand import hand_kinematics

        m = self._model_of(states)
        site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, self.hand_point)
        if site < 0:
            raise SynergistError(f"thesis arm: the model has no site {self.hand_point!r} at the hand")
        data = self._datas.get(id(m))
        if data is None:
            data = self._datas[id(m)] = mujoco.MjData(m)
        return hand_kinematics(m, data, site, states)

    def simulate(self, u, rate_hz=100.0, q0=None, qd0=None, base=None):
        """One throw: ``u`` (T x 6) -> ``simulate.SimResult`` (t s, q (T x 3) rad, seconds, act)."""
        from . import simulate as S

        return S.simulate(self.model_for(base), u, rate_hz, q0, qd0, base=base)

    def simulate_batch(self, u, rate_hz=100.0, q0=None, qd0=None, base=None, threads=2, models=None):
        """B throws: u (B x T x 6) -> q (B x T x 3) rad."""
        from . import simulate as S

        return S.simulate_batch(self.model_for(base), u, rate_hz, q0, qd0, threads, models=models, base=base)

    def trunk(self, ja, rate_hz=100.0, n_frames=None, cutoff_hz=10.0):
        """The trunk's ``sim.base.BaseTrajectory`` at ``rate_hz`` (Hz) from a ``JointAngles``
        (``analysis.angles``: thorax_origin_m, thorax_axes), ``n_frames`` samples from the
        recording's first (default: its length); ``cutoff_hz`` low-pass (Hz)."""
        from .. import base as SB
        from . import model as Mo

        t = SB.sample_times(ja, rate_hz, n_frames)
        return SB.from_joint_angles(ja, t, Mo.thorax_point(self._desc()), Mo.THORAX_AXES0, cutoff_hz)


    def motion(self, path, rate_hz=200.0, cutoff_hz=None, side="auto", shoulder="elevation"):
        """Targets from a recording: :func:`motion_targets` (q (T x 3) rad, base None: the trunk
        is fixed, info); ``cutoff_hz`` unused (the inverse dynamics filter)."""
        q, info = motion_targets(path, rate_hz, side, shoulder)
        return q, None, info

    def start(self, q, rate_hz, cutoff_hz=None):
        """(q0 (3,) rad, qd0 (3,) rad/s) a throw of the motion ``q`` (T x 3) starts from: its
        first smoothed pose and rates (``sim.inverse.derivatives``, as the inverse dynamics)."""
        from ..inverse import derivatives

        qs, qd, _ = derivatives(np.asarray(q, dtype=float), rate_hz, cutoff_hz)
        return qs[0], qd[0]

    def inverse(self, q, rate_hz=100.0, base=None, cutoff_hz=None):
        """``sim.inverse.InverseResult`` of the motion ``q`` (T x 3) rad (fixed trunk)."""
        from .. import inverse

        return inverse.inverse_dynamics(self.model, q, rate_hz, cutoff_hz=cutoff_hz)

    # --- adaptation and key optimisation (the room's own settings pass through ``kw``) ------------
    def _weights(self, W, mapping):
        return np.asarray(W, dtype=float) if mapping is None else mapping.weights(W)

    def adapt(self, W, C, q_target, rate_hz=100.0, q0=None, base=None, mapping=None, **kw):
        """Muscle-parameter adaptation (Eq 4.8, ``adapt.adapt``: starts, seed, dofs, threads,
        max_iter, tol_r2, scatter in ``kw``) of this arm's description so that W (6 x N, or
        rows through ``mapping``), C (N x T) reproduce ``q_target`` (T x 3 rad); the throw
        starts at rest at q_target[0] (``q0`` unused) on the fixed trunk. Returns
        ``adapt.AdaptResult``."""
        from . import adapt as TA

        if base is not None:
            raise SynergistError("thesis arm: adaptation runs on the fixed trunk; give base=None")
        return TA.adapt(self._desc(), self._weights(W, mapping), C, q_target, rate_hz, **kw)

    def key_problem(self, W, key_frames, key_values, target_idx, target_q, rate_hz=100.0, q0=None, base=None,
                    mapping=None, **kw):
        """``optimise.KeyProblem`` of the c_i keys for the targets ``target_q`` (rad) at the frames
        ``target_idx`` (``kw``: settings, n_frames, C_orig, qd0, cancel)."""
        from . import optimise as TO

        return TO.KeyProblem(self.model_for(base), self._weights(W, mapping), key_frames, key_values, target_idx,
                             target_q, kw.pop("settings", None), rate_hz=rate_hz, q0=q0, base=base, **kw)

    def optimise_keys(self, W, key_frames, key_values, target_idx, target_q, rate_hz=100.0, q0=None, base=None,
                      mapping=None, **kw):
        """``optimise.optimise_keys`` (the keyframe method) on this arm (``kw``: settings,
        n_frames, C_orig, qd0, q_reference, progress, cancel). Returns ``optimise.OptResult``."""
        from . import optimise as TO

        return TO.optimise_keys(self.model_for(base), self._weights(W, mapping), key_frames, key_values, target_idx,
                                target_q, kw.pop("settings", None), rate_hz=rate_hz, q0=q0, base=base, **kw)

    def muscle_map(self, channels, settings=None):
        """``sim.myoarm.muscle_map.MuscleMap`` of EMG ``channels`` onto m1..m6: m_j <- the channel
        naming ``MUSCLE_EMG[m_j]``; the others at the baseline."""
        from ...analysis import channels as Ch
        from ..myoarm import muscle_map as MM
        from .description import MUSCLE_EMG

        table = {m.lower(): (j,) for j, m in MUSCLE_EMG.items()}
        extra = {ch: list(table[MM.clean(ch).replace("_", "")]) for ch in channels
                 if MM.clean(ch).replace("_", "") in table}
        for ch in channels:
            t = Ch.muscle_for(ch)
            if t and t.lower() in table and ch not in extra:
                extra[ch] = list(table[t.lower()])
        s = dict(settings or {})
        s["channels"] = {**extra, **(s.get("channels") or {})}
        s.setdefault("unmapped", "baseline")
        return MM.build(list(channels), self.muscles, s)

    def published(self):
        """{muscle: {"F0_N": .., "l_o_m": ..}} the description's (unadapted) values (N, m)."""
        return {m["name"]: {"F0_N": m["F0_N"], "l_o_m": m["l_o_m"]} for m in self._desc()["muscles"]}

    def summary(self):
        """JSON-ready: model, dofs, muscles, options, removed, nq, nu, timestep_s (s)."""
        return {"model": self.kind, "dofs": list(self.dofs), "muscles": list(self.muscles),
                "options": dict(self.options), "removed": {k: list(v) for k, v in self.removed.items()},
                "nq": int(self.model.nq), "nu": int(self.model.nu), "timestep_s": float(self.model.opt.timestep)}


def rows_for_muscles(W, names, where="synergies"):
    """W's rows (named by EMG names or m1..m6) in m1..m6 order; ``where`` names the source in
    the one-line error for a missing muscle."""
    from .description import MUSCLE_EMG, MUSCLES

    by_emg = {v: k for k, v in MUSCLE_EMG.items()}
    keys = [by_emg.get(n, n) for n in names]
    missing = [m for m in MUSCLES if m not in keys]
    if missing:
        raise SynergistError(f"{where}: synergy rows {list(names)} lack muscle(s) "
                             f"{', '.join(f'{m} ({MUSCLE_EMG[m]})' for m in missing)}")
    return np.asarray(W)[[keys.index(m) for m in MUSCLES]]


def motion_targets(path, rate_hz=200.0, side="auto", shoulder="elevation"):
    """The thesis arm's targets from a recording with markers (C3D) or an angles.csv: (q (T x 3)
    rad shoulder, elbow, wrist resampled to ``rate_hz`` Hz by a cubic spline, info dict with
    the source rate, side, release time s and frame). Uses ``analysis.angles``."""
    from scipy.interpolate import CubicSpline

    from ...analysis import angles

    tg = angles.load_targets(path, side=side)
    q, info = angles.thesis_targets(tg, shoulder=shoulder)
    q = np.asarray(q, dtype=float).T
    t = np.asarray(tg.time_s, dtype=float) - float(tg.time_s[0])
    if t.size < 4:
        raise SynergistError(f"{path}: {t.size} frames of angles; a motion needs at least 4")
    tn = np.arange(0.0, t[-1] + 1e-9, 1.0 / float(rate_hz))
    info = dict(info or {})
    info.update(source=str(path), side=getattr(tg, "side", side),
                source_rate_hz=float(getattr(tg, "rate_hz", 0) or 0), rate_hz=float(rate_hz),
                t0_s=float(tg.time_s[0]))
    events = (getattr(tg, "info", None) or {}).get("events", {}) or {}
    if "release_s" in events:  # the recording's release (hand-marker speed peak), as a frame at rate_hz
        info["release_s"] = float(events["release_s"]) - float(tg.time_s[0])
        info["release_frame"] = int(round(info["release_s"] * float(rate_hz)))
    return CubicSpline(t, q, axis=0)(tn), info
