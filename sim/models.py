"""The arm model choice: ``load_model("thesis" | "myoarm")`` behind one interface (bpy-free).

- ``"thesis"``: the thesis's arm (``sim/description.py`` + ``sim/model.py``: three sagittal
  hinges, six muscles m1..m6 on constant moment arms), unchanged; the default, for
  reproducing the thesis. Its trunk is fixed (a moving trunk for it is requested from the
  description's owner; passing a moving ``base`` raises).
- ``"myoarm"``: MyoArm from the pinned myo-sim package (``sim/myoarm``), 7 arm DoF, its
  published muscles; the trunk follows a recorded thorax (``sim/myoarm/base.py``).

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

    def simulate(self, u, rate_hz=100.0, q0=None, qd0=None, base=None):
        """One throw; returns a SimResult (t, q (T x dofs) rad, seconds, act)."""
        if self.kind == "myoarm":
            from .myoarm import simulate as MS

            return MS.simulate(self.model, u, rate_hz, q0, qd0, base)
        from . import simulate as S

        _fixed_trunk(base)
        return S.simulate(self.model, u, rate_hz, q0, qd0)

    def simulate_batch(self, u, rate_hz=100.0, q0=None, qd0=None, base=None, threads=2, models=None):
        """B throws: u (B x T x muscles) -> q (B x T x dofs) rad."""
        if self.kind == "myoarm":
            from .myoarm import simulate as MS

            return MS.simulate_batch(self.model, u, rate_hz, q0, qd0, base, threads, models)
        from . import simulate as S

        _fixed_trunk(base)
        return S.simulate_batch(self.model, u, rate_hz, q0, qd0, threads, models=models)

    def muscle_map(self, channels, settings=None):
        """:class:`sim.myoarm.muscle_map.MuscleMap` of EMG ``channels`` onto this model."""
        from .myoarm import muscle_map as MM

        if self.kind == "myoarm":
            return MM.build(channels, self.muscles, settings)
        from .description import MUSCLE_EMG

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


def _fixed_trunk(base):
    if base is not None and np.any(np.abs(base.qpos - base.qpos[0]) > 0):
        raise SynergistError("thesis arm: its trunk is fixed; a moving trunk (--model myoarm) is "
                             "only available for MyoArm so far")


def load_model(kind="thesis", desc=None, **options):
    """An :class:`ArmModel`. ``kind``: "thesis" (``desc``: its description, default
    ``description.default_description()``) or "myoarm" (``options``: the fields of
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
        if options:
            raise SynergistError(f"thesis arm: unknown option(s) {', '.join(sorted(options))}")
        from . import description as D
        from . import model as Mo

        desc = desc if desc is not None else D.default_description()
        return ArmModel("thesis", Mo.build_model(desc), tuple(D.DOFS), tuple(D.MUSCLES), desc=desc)
    raise SynergistError(f"model {kind!r}: choose one of {', '.join(KINDS)}")
