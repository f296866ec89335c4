"""Inverse dynamics of a recorded motion (sim/inverse.py) on the thesis arm."""

import mujoco
import numpy as np
import pytest

from synergist.errors import SynergistError
from synergist.sim import description, inverse, model, simulate, static_opt

RATE_HZ = 100.0
W_PLANTED = np.array([[0.90, 0.15], [0.10, 0.55], [0.15, 0.85], [0.80, 0.15], [0.70, 0.10], [0.10, 0.75]])


def planted_motion(T=120, rate_hz=RATE_HZ):
    """A throw simulated from known synergies: W (6 x 2), C (2 x T), q (T x 3) rad, act (T x 6)."""
    W = W_PLANTED / np.linalg.norm(W_PLANTED, axis=0)
    t = np.arange(T) / rate_hz
    c1 = 0.9 * np.exp(-0.5 * ((t - 0.7) / 0.12) ** 2)
    c2 = 0.04 + 0.6 * np.exp(-0.5 * ((t - 0.4) / 0.09) ** 2) + 0.45 * np.exp(-0.5 * ((t - 0.95) / 0.08) ** 2)
    C = np.stack([c1, c2])
    arm = model.build_model(description.default_description())
    a = simulate.activations_from_synergies(W, C)
    res = simulate.simulate(arm, a, rate_hz, q0=simulate.equilibrium(arm, a[0]))
    return arm, W, C, res.q, res.act


@pytest.fixture(scope="module")
def motion():
    return planted_motion()


def test_derivatives_of_a_sine_match_the_analytic_ones():
    t = np.arange(200) / RATE_HZ
    q = np.sin(2 * np.pi * 1.5 * t)
    qs, qd, qdd = inverse.derivatives(q, RATE_HZ)
    w = 2 * np.pi * 1.5
    inner = slice(10, -10)
    assert np.allclose(qs, q)
    assert np.max(np.abs(qd[inner] - w * np.cos(w * t[inner]))) < 1e-3 * w
    assert np.max(np.abs(qdd[inner] + w * w * np.sin(w * t[inner]))) < 1e-2 * w * w
    _, qd_f, _ = inverse.derivatives(q + 0.01 * np.sin(2 * np.pi * 40 * t), RATE_HZ, cutoff_hz=10.0)
    assert np.max(np.abs(qd_f[inner] - w * np.cos(w * t[inner]))) < 0.05 * w  # the 40 Hz ripple is gone


def test_inverse_torques_equal_the_torques_of_the_muscles_that_made_the_motion(motion):
    arm, _, _, q, act = motion
    inv = inverse.inverse_dynamics(arm, q, RATE_HZ)
    assert inv.tau.shape == (q.shape[0], 3)
    ids, _ = static_opt.muscle_actuators(arm)
    _, vadr = inverse.joint_addresses(arm, description.DOFS)
    data = mujoco.MjData(arm)
    tau_true = np.empty_like(inv.tau)
    for k in range(q.shape[0]):
        data.qpos[:3], data.qvel[:3] = inv.q[k], inv.qd[k]
        A, c = static_opt.torque_map(arm, data, ids, vadr)
        tau_true[k] = A @ act[k] + c
    err = np.sqrt(np.mean((tau_true - inv.tau) ** 2, axis=0))
    scale = np.sqrt(np.mean(inv.tau ** 2, axis=0))
    # the 100 Hz spline derivatives against the 1 ms physics: within 2 % of the torque
    assert np.all(err < 0.02 * scale), (err, scale)


def test_inverse_dynamics_rejects_bad_input(motion):
    arm, _, _, q, _ = motion
    with pytest.raises(SynergistError, match="no joint 'knee'"):
        inverse.inverse_dynamics(arm, q, RATE_HZ, joints=("shoulder", "elbow", "knee"))
    with pytest.raises(SynergistError, match="not T x 3"):
        inverse.inverse_dynamics(arm, q[:, :2], RATE_HZ)
    with pytest.raises(SynergistError, match="Nyquist"):
        inverse.inverse_dynamics(arm, q, RATE_HZ, cutoff_hz=80.0)
    with pytest.raises(SynergistError, match="no angles for joint"):
        inverse.inverse_dynamics(arm, {"shoulder": q[:, 0]}, RATE_HZ)
