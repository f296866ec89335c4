"""The arm model choice: ``load_model("thesis" | "myoarm")`` behind one interface (bpy-free).

- ``"thesis"``: the thesis's arm (``sim/thesis/description.py`` + ``sim/thesis/model.py``: three sagittal
  hinges, six muscles m1..m6 on constant moment arms), unchanged; the default, for
  reproducing the thesis. Its trunk is fixed unless a ``base`` trajectory is given: then the
  same arm hanging from a moving thorax (``settings.base``, ``sim/thesis/model.py``; built once, on
  first use) rides on it, its three hinges relative to the thorax.
- ``"myoarm"``: MyoArm from the pinned myo-sim package (``sim/myoarm``), 7 arm DoF, its
  published muscles; the trunk follows a recorded thorax (``sim/myoarm/base.py``).

The trunk's trajectory for either model: ``sim.base.BaseTrajectory``;
:meth:`ArmModel.trunk_from_angles` builds it from the markers' thorax pose
(``analysis.angles`` ``JointAngles``).

Both give :class:`ArmModel`: ``dofs``, ``muscles``, ``simulate`` / ``simulate_batch`` with
excitations (T x muscles) in [0, 1] at ``rate_hz``, ``muscle_map(channels)`` (EMG channel
names -> the model's muscles, with the report of what drives each muscle), ``published()``
(every muscle's published F0 (N) and optimal fibre length (m)) and ``summary()`` for reports.
"""

from dataclasses import dataclass, field

import numpy as np

from ..errors import SynergistError

KINDS = ("thesis", "myoarm")


@dataclass
class ArmModel:
    kind: str
    model: object                 # mujoco.MjModel
    dofs: tuple
    muscles: tuple
    options: dict = field(default_factory=dict)
    removed: dict = field(default_factory=dict)
    desc: dict = None             # the thesis arm's description
    base_model: object = field(default=None, repr=False)  # the thesis arm on a moving trunk (built on use)

    def _thesis(self, base):
        """The compiled thesis arm for ``base``: this model, or its moving-trunk variant."""
        from .thesis import simulate as S

        if base is None or S.model_info(self.model)["base"] is not None:
            return self.model
        if self.base_model is None:
            from .thesis import description as D
            from .thesis import model as Mo

            self.base_model = Mo.build_model(D.with_base(self.desc))
        return self.base_model

    def trunk_from_angles(self, ja, rate_hz=100.0, n_frames=None, cutoff_hz=10.0):
        """The trunk's ``sim.base.BaseTrajectory`` for this model at ``rate_hz`` (Hz) from a
        ``JointAngles`` (``analysis.angles``: thorax_origin_m, thorax_axes; a left arm is
        mirrored with it), ``n_frames`` samples from the recording's first (default: its length)."""
        from . import base as SB

        if n_frames is None:
            n_frames = int(np.floor((len(ja.time_s) - 1) / float(ja.rate_hz) * rate_hz + 1e-9)) + 1
        t = np.arange(int(n_frames)) / float(rate_hz)
        if self.kind == "myoarm":
            from .myoarm import spec as Sp

            return SB.from_joint_angles(ja, t, Sp.base_point(self.model), Sp.THORAX_AXES0, cutoff_hz)
        from .thesis import model as Mo

        return SB.from_joint_angles(ja, t, Mo.thorax_point(self.desc), Mo.THORAX_AXES0, cutoff_hz)

    def simulate(self, u, rate_hz=100.0, q0=None, qd0=None, base=None):
        """One throw; returns a SimResult (t, q (T x dofs) rad, seconds, act)."""
        if self.kind == "myoarm":
            from .myoarm import simulate as MS

            return MS.simulate(self.model, u, rate_hz, q0, qd0, base)
        from .thesis import simulate as S

        return S.simulate(self._thesis(base), u, rate_hz, q0, qd0, base=base)

    def simulate_batch(self, u, rate_hz=100.0, q0=None, qd0=None, base=None, threads=2, models=None):
        """B throws: u (B x T x muscles) -> q (B x T x dofs) rad."""
        if self.kind == "myoarm":
            from .myoarm import simulate as MS

            return MS.simulate_batch(self.model, u, rate_hz, q0, qd0, base, threads, models)
        from .thesis import simulate as S

        return S.simulate_batch(self._thesis(base), u, rate_hz, q0, qd0, threads, models=models, base=base)

    def muscle_map(self, channels, settings=None):
        """:class:`sim.myoarm.muscle_map.MuscleMap` of EMG ``channels`` onto this model."""
        from .myoarm import muscle_map as MM

        if self.kind == "myoarm":
            return MM.build(channels, self.muscles, settings)
        from .thesis.description import MUSCLE_EMG

        # the thesis arm: m_j <- the channel naming MUSCLE_EMG[m_j]; others at the baseline
        table = {m.lower(): (j,) for j, m in MUSCLE_EMG.items()}
        extra = {ch: list(table[MM.clean(ch).replace("_", "")]) for ch in channels
                 if MM.clean(ch).replace("_", "") in table}
        from ..analysis import channels as Ch

        for ch in channels:
            t = Ch.muscle_for(ch)
            if t and t.lower() in table and ch not in extra:
                extra[ch] = list(table[t.lower()])
        s = dict(settings or {})
        s["channels"] = {**extra, **(s.get("channels") or {})}
        s.setdefault("unmapped", "baseline")
        mm = MM.build([c for c in channels], self.muscles, s)
        return mm

    def published(self):
        """{muscle: {"F0_N": .., "l_o_m": ..}} the published (unadapted) values."""
        if self.kind == "myoarm":
            from .myoarm import adapt as MA

            return MA.published(self.model)
        return {m["name"]: {"F0_N": m["F0_N"], "l_o_m": m["l_o_m"]} for m in self.desc["muscles"]}

    def summary(self):
        return {"model": self.kind, "dofs": list(self.dofs), "muscles": list(self.muscles),
                "options": dict(self.options), "removed": {k: list(v) for k, v in self.removed.items()},
                "nq": int(self.model.nq), "nu": int(self.model.nu), "timestep_s": float(self.model.opt.timestep)}


def load_model(kind="thesis", desc=None, **options):
    """An :class:`ArmModel`. ``kind``: "thesis" (``desc``: its description, default
    ``description.default_description()``; option ``base=True``: build it on the moving trunk
    at once, ``settings.base``) or "myoarm" (``options``: the fields of
    ``sim.myoarm.spec.Options``: lock_fingers, hand_muscles, contacts, girdle, base,
    timestep_s)."""
    if kind == "myoarm":
        from .myoarm import simulate as MS
        from .myoarm import spec as Sp

        try:
            opts = Sp.Options(**options)
        except TypeError as exc:
            raise SynergistError(f"myoarm: {exc}") from None
        model, removed = Sp.build(opts)
        from dataclasses import asdict

        return ArmModel("myoarm", model, Sp.DOFS, MS.info(model).muscle_names, asdict(opts), removed)
    if kind == "thesis":
        base = options.pop("base", None)
        if options:
            raise SynergistError(f"thesis arm: unknown option(s) {', '.join(sorted(options))}")
        from .thesis import description as D
        from .thesis import model as Mo

        desc = desc if desc is not None else D.default_description()
        if base is not None:
            if not isinstance(base, bool):
                raise SynergistError(f"thesis arm: base = {base!r} must be true or false")
            desc = D.with_base(desc, base)
        return ArmModel("thesis", Mo.build_model(desc), tuple(D.DOFS), tuple(D.MUSCLES),
                        options={"base": Mo.has_base(desc)}, desc=desc)
    raise SynergistError(f"model {kind!r}: choose one of {', '.join(KINDS)}")
