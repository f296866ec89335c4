"""Both arms behind one interface: ``sim.arm.Arm``, the registry ``ARMS`` and ``load_arm``
(sim/arm.py, sim/thesis/arm.py, sim/myoarm/arm.py), on a short rollout (0.2 s at 100 Hz)."""

from types import SimpleNamespace

import numpy as np
import pytest

from synergist import defaults
from synergist.errors import SynergistError
from synergist.sim import arm as A
from synergist.sim import direct

RATE_HZ = 100.0
T = 21  # 0.2 s
# MyoArm's fast build (tests/core/test_myoarm.py): locked girdle, no hand muscles, 5 ms
BUILDS = {"thesis": {}, "myoarm": {"girdle": "locked", "hand_muscles": "none", "timestep_s": 0.005}}
NDOF = {"thesis": 3, "myoarm": 7}


@pytest.fixture(scope="module", params=sorted(A.ARMS))
def arm(request):
    return A.load_arm(request.param, **BUILDS[request.param])


def _u(arm, B=None, level=0.15):
    shape = (T, len(arm.muscles)) if B is None else (B, T, len(arm.muscles))
    return np.full(shape, level)


def _thorax(n=41, rate_hz=100.0):
    """A synthetic ``JointAngles``' thorax: IJ 1.4 m up moving 0.1 m forward, turning 20 deg about
    the vertical (ISB axes in a z-up lab: X anterior, Y superior, Z right)."""
    t = np.arange(n) / rate_hz
    turn = np.radians(20.0) * t / t[-1]
    axes = np.empty((n, 3, 3))
    for k, a in enumerate(turn):
        c, s = np.cos(a), np.sin(a)
        axes[k] = np.column_stack([(c, s, 0.0), (0.0, 0.0, 1.0), (s, -c, 0.0)])
    origin = np.column_stack([0.1 * t / t[-1], np.zeros(n), np.full(n, 1.4)])
    return SimpleNamespace(time_s=t, rate_hz=rate_hz, thorax_origin_m=origin, thorax_axes=axes, side="R",
                           source="synthetic")


def test_registry_and_protocol(arm):
    assert A.ARMS[arm.kind] is type(arm) and arm.kind in A.KINDS
    assert isinstance(arm, A.Arm)
    assert len(arm.dofs) == NDOF[arm.kind] and 0 < len(arm.muscles) <= arm.model.nu
    assert arm.default_rule in ("slope", "vaf", "mse")
    s = arm.summary()
    assert set(s) == {"model", "dofs", "muscles", "options", "removed", "nq", "nu", "timestep_s"}
    assert s["model"] == arm.kind and s["dofs"] == list(arm.dofs) and s["muscles"] == list(arm.muscles)
    pub = arm.published()
    assert set(pub) == set(arm.muscles) and all(v["F0_N"] > 0 and v["l_o_m"] > 0 for v in pub.values())


def test_rollout_angles_hand_shapes(arm):
    states = arm.rollout(_u(arm, B=2), RATE_HZ, threads=2)
    assert states.ndim == 3 and states.shape[:2] == (2, T)
    q = arm.angles(states)
    pos, vel = arm.hand(states)
    assert q.shape == (2, T, NDOF[arm.kind]) and pos.shape == (2, T, 3) and vel.shape == (2, T, 3)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))
    one = arm.rollout(_u(arm), RATE_HZ)
    assert one.shape == states.shape[1:]
    np.testing.assert_allclose(one, states[0], atol=1e-12)
    # simulate() and the full-state rollout are the same throw
    np.testing.assert_allclose(arm.simulate(_u(arm), RATE_HZ).q, arm.angles(one), atol=1e-9)
    # the hand's velocity is its position's rate (m/s): finite differences after the first, transient interval
    fd = np.diff(pos[0], axis=0)[1:] * RATE_HZ
    mid = 0.5 * (vel[0, 2:] + vel[0, 1:-1])
    assert np.abs(fd - mid).max() <= 0.2 * np.linalg.norm(mid, axis=1).max() + 1e-3


def test_excitations(arm):
    N = 2
    W = np.full((len(arm.muscles), N), 0.4)
    C = np.tile(np.linspace(0.0, 2.0, T), (N, 1))
    u = arm.excitations(W, C)
    assert u.shape == (T, len(arm.muscles)) and u.min() >= 0.0 and u.max() == 1.0
    np.testing.assert_allclose(arm.rows(W[::-1], list(arm.muscles)[::-1]), W)
    with pytest.raises(SynergistError) as err:
        arm.rows(W[1:], list(arm.muscles)[1:], "x.json")
    assert str(err.value).startswith("x.json") and "\n" not in str(err.value)


def test_trunk_from_synthetic_angles(arm):
    tr = arm.trunk(_thorax(), RATE_HZ, n_frames=T)
    assert tr.n_frames == T and tr.qpos.shape == (T, 6) and tr.rate_hz == RATE_HZ
    assert np.ptp(tr.qpos[:, :3], axis=0).max() > 0.01 and tr.moves()
    states = arm.rollout(_u(arm, B=1), RATE_HZ, base=tr)
    assert arm.angles(states).shape == (1, T, NDOF[arm.kind]) and arm.hand(states)[0].shape == (1, T, 3)
    # the trunk trajectory may be longer than the throw: its first frames are used
    longer = arm.trunk(_thorax(), RATE_HZ, n_frames=T + 10)
    np.testing.assert_array_equal(arm.rollout(_u(arm, B=1), RATE_HZ, base=longer),
                                  arm.rollout(_u(arm, B=1), RATE_HZ, base=longer.head(T)))
    with pytest.raises(SynergistError, match="frames"):
        arm.rollout(_u(arm, B=1), RATE_HZ, base=tr.head(T - 5))


def test_direct_binds_any_arm(arm):
    throw = direct.Throw(arm, RATE_HZ, threads=1)
    assert throw.joints == list(arm.dofs) and throw.muscles == list(arm.muscles)
    states = throw.run(_u(arm, B=1))
    assert throw.angles(states).shape == (1, T, NDOF[arm.kind])
    assert throw.rollouts >= 1
    W = np.full((len(arm.muscles), 1), 0.3)
    C = np.full((1, T), 0.5)
    rel = direct.original_release(throw, W, C, release_frame=T - 2)
    assert rel["release_frame"] == T - 2 and np.isfinite(rel["release_speed_m_s"])


def test_key_optimisation_recovers_a_planted_throw(arm):
    """``optimise_keys`` through the arm (each room's own settings in ``kw``), on the 0.2 s throw
    of constant keys 0.4 started from keys 0.3; ``adapt`` and ``key_problem`` are there too."""
    from synergist.sim.thesis.optimise import OptimiseSettings

    own = {"thesis": {"settings": OptimiseSettings(max_iter=3)}, "myoarm": {"max_iter": 3}}
    W = np.full((len(arm.muscles), 1), 0.3)
    q = arm.simulate(arm.excitations(W, np.full((1, T), 0.4)), RATE_HZ).q
    kf, kv = np.array([0, 10, 20]), np.full((1, 3), 0.3)
    assert arm.key_problem(W, kf, kv, np.arange(T), q, RATE_HZ, q0=q[0]) is not None
    res = arm.optimise_keys(W, kf, kv, np.arange(T), q, RATE_HZ, q0=q[0], **dict(own[arm.kind]))
    assert set(res.r2_after) == set(arm.dofs) and min(res.r2_after.values()) > 0.5
    assert callable(arm.adapt)


def test_unknown_kind_refused_in_one_line():
    for bad in ("opensim", None, 3):
        with pytest.raises(SynergistError) as err:
            A.load_arm(bad)
        assert "choose one of thesis, myoarm" in str(err.value) and "\n" not in str(err.value)
        assert repr(bad) in str(err.value)


def test_myoarm_default_build_is_the_one_in_defaults():
    arm = A.load_arm("myoarm")
    assert {k: arm.options[k] for k in defaults.MYOARM_BUILD} == dict(defaults.MYOARM_BUILD)
    from synergist.cli import myoarm as cli_myoarm

    assert cli_myoarm._options("") == {k: v for k, v in defaults.MYOARM_BUILD.items()}
