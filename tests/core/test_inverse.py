"""Inverse dynamics of a recorded motion (sim/inverse.py) on the thesis arm."""

import mujoco
import numpy as np
import pytest

from synergist.errors import SynergistError
from synergist.sim.thesis import description
from synergist.sim import inverse, static_opt

RATE_HZ = 100.0  # the rate of conftest.synergy_motion


@pytest.fixture(scope="module")
def motion(synergy_motion):
    return synergy_motion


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
