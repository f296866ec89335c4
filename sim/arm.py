"""The arm model choice: :class:`Arm`, the one interface both arms implement, and the registry
:data:`ARMS` (bpy-free).

- ``"thesis"``: the thesis's arm (``sim/thesis/arm.py``: :class:`~.thesis.arm.ThesisArm`; three
  sagittal hinges, six muscles m1..m6 on constant moment arms), the default, for reproducing
  the thesis. Its trunk is fixed unless a ``base`` trajectory is given: then the same arm
  hanging from a moving thorax rides on it, its three hinges relative to the thorax.
- ``"myoarm"``: MyoArm from the pinned myo-sim package (``sim/myoarm/arm.py``:
  :class:`~.myoarm.arm.MyoArm`), 7 arm DoF, its published muscles; the trunk follows a recorded
  thorax. Its default build: ``defaults.MYOARM_BUILD``.

``load_arm(kind, **build)`` builds one; code above ``sim/`` works on the :class:`Arm` it gets
and never on the arm's name. The trunk's trajectory for either: ``sim.base.BaseTrajectory``,
from the markers' thorax pose by ``arm.trunk(JointAngles, rate_hz)``.
"""

from typing import Protocol, runtime_checkable

from ..errors import SynergistError
from .myoarm.arm import MyoArm
from .thesis.arm import ThesisArm


@runtime_checkable
class Arm(Protocol):
    """What every arm model offers (units: rad, rad/s, s, m, m/s, N, Hz).

    - ``kind`` its name in :data:`ARMS`; ``model`` the compiled ``mujoco.MjModel``; ``dofs``
      the muscle-driven (or prescribed) arm coordinates; ``muscles`` the actuated muscles, in
      the excitations' column order; ``options`` the build; ``default_rule`` the motion
      pipeline's model-order rule; ``hand_point`` the site/body at the hand.
    - ``excitations(W, C, channels=None, mapping=None)`` -> (T x muscles) in [0, 1] from W
      (rows: muscles, or the named ``channels``) and C (N x T), or through a ``MuscleMap``.
    - ``rollout(U, rate_hz, q0, qd0, base, threads)`` -> full-physics states (B x T x nstate)
      for U (B x T x muscles); ``controls(U, rate_hz, q0, qd0, base)`` -> ``sim.resume.Steps``
      (per-physics-step controls, initial states, steps per sample, model) of that rollout (``sim.resume`` re-uses a
      rollout's start for others that share it); ``angles(states)`` -> (... x dofs) rad; ``hand(states)`` ->
      (position (... x 3) m, velocity (... x 3) m/s); ``linear_rollout(...)`` a
      linearisable rollout (``sim.thesis.sensitivity.ArmRollout``) or None.
    - ``simulate(u, rate_hz, q0, qd0, base)`` -> SimResult (t, q, seconds, act);
      ``simulate_batch(...)`` -> q (B x T x dofs).
    - ``trunk(angles, rate_hz, n_frames, cutoff_hz)`` the trunk's ``BaseTrajectory`` from a
      ``JointAngles``; ``motion(path, rate_hz, cutoff_hz, side)`` -> (q, base or None, info)
      targets from a recording; ``start(q, rate_hz, cutoff_hz)`` -> (q0, qd0 or None);
      ``inverse(q, rate_hz, base, cutoff_hz)`` -> ``sim.inverse.InverseResult``.
    - ``adapt(W, C, q_target, rate_hz, q0, base, mapping, **kw)`` the arm's own parameter
      adaptation; ``key_problem(...)`` / ``optimise_keys(W, key_frames, key_values,
      target_idx, target_q, rate_hz, q0, base, mapping, **kw)`` its keyframe optimisation (the
      room's own settings in ``kw``).
    - ``rows(W, names, where)`` W's rows in the model's muscle order; ``muscle_map(channels,
      settings)`` -> ``MuscleMap``; ``published()`` {muscle: {F0_N, l_o_m, ...}};
      ``summary()`` JSON-ready {model, dofs, muscles, options, removed, nq, nu, timestep_s}.
    - class methods ``build(**options)`` and ``for_synergies(syn, path, desc_path)`` -> (arm,
      description path or None): the arm a synergies JSON was made on.
    """

    kind: str
    model: object
    dofs: tuple
    muscles: tuple
    options: dict
    default_rule: str
    hand_point: str

    def excitations(self, W, C, channels=None, mapping=None): ...

    def rollout(self, U, rate_hz=100.0, q0=None, qd0=None, base=None, threads=2): ...

    def controls(self, U, rate_hz=100.0, q0=None, qd0=None, base=None): ...

    def linear_rollout(self, rate_hz=100.0, q0=None, qd0=None, base=None, threads=2): ...

    def angles(self, states): ...

    def hand(self, states): ...

    def simulate(self, u, rate_hz=100.0, q0=None, qd0=None, base=None): ...

    def simulate_batch(self, u, rate_hz=100.0, q0=None, qd0=None, base=None, threads=2, models=None): ...

    def trunk(self, ja, rate_hz=100.0, n_frames=None, cutoff_hz=10.0): ...

    def motion(self, path, rate_hz=200.0, cutoff_hz=None, side="auto"): ...

    def start(self, q, rate_hz, cutoff_hz=None): ...

    def inverse(self, q, rate_hz=100.0, base=None, cutoff_hz=None): ...

    def rows(self, W, names, where="synergies"): ...

    def adapt(self, W, C, q_target, rate_hz=100.0, q0=None, base=None, mapping=None, **kw): ...

    def key_problem(self, W, key_frames, key_values, target_idx, target_q, rate_hz=100.0, q0=None, base=None,
                    mapping=None, **kw): ...

    def optimise_keys(self, W, key_frames, key_values, target_idx, target_q, rate_hz=100.0, q0=None, base=None,
                      mapping=None, **kw): ...

    def muscle_map(self, channels, settings=None): ...

    def published(self): ...

    def summary(self): ...


ARMS = {ThesisArm.kind: ThesisArm, MyoArm.kind: MyoArm}
KINDS = tuple(ARMS)
DEFAULT_KIND = ThesisArm.kind   # what a synergies JSON without a "model" key was made on


def arm_class(kind):
    """The class of ``kind`` in :data:`ARMS`; unknown: a one-line ``SynergistError``."""
    try:
        return ARMS[kind]
    except (KeyError, TypeError):
        raise SynergistError(f"model {kind!r}: choose one of {', '.join(KINDS)}") from None


def load_arm(kind="thesis", **build):
    """The :class:`Arm` ``kind`` built with ``build``: the thesis arm (``desc`` its description,
    default ``description.default_description()``; ``base=True`` on the moving trunk at once)
    or MyoArm (the fields of ``sim.myoarm.spec.Options``: lock_fingers, hand_muscles, contacts,
    girdle, base, timestep_s (s), kinematic, each over MyoArm's one default build
    ``defaults.MYOARM_BUILD``). An unknown ``kind``: a one-line ``SynergistError``."""
    return arm_class(kind).build(**build)


