"""Shared fixtures of the core tests (bpy-free); helper modules of this folder (``perturb``) import by name."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.append(str(Path(__file__).resolve().parent))  # after tests/blender: no name of theirs is shadowed

RATE_HZ = 100.0
W_PLANTED = np.array([[0.90, 0.15], [0.10, 0.55], [0.15, 0.85], [0.80, 0.15], [0.70, 0.10], [0.10, 0.75]])


def planted_motion(T=120, rate_hz=RATE_HZ):
    """A throw simulated from known synergies: arm, W (6 x 2, unit columns), C (2 x T),
    q (T x 3) rad, act (T x 6)."""
    from synergist.sim.thesis import description, model, simulate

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
def synergy_motion():
    """:func:`planted_motion` at 100 Hz, 120 samples: (arm, W, C, q, act), built once per module."""
    return planted_motion()


@pytest.fixture(scope="module")
def arm():
    """The default thesis arm (MjModel)."""
    from synergist.sim.thesis import description, model

    return model.build_model(description.default_description())


@pytest.fixture(scope="module")
def throw():
    """The planted 7 m demo throw: W (6 x 2), C (2 x 200), target angles (200 x 3) rad at 100 Hz."""
    from synergist.demo import data as demo_data
    from synergist.demo import targets as demo_targets

    W, trials = demo_data.make_trials(seed=0)
    trial = [t for t in trials if t["condition"] == "7m"][-1]
    return W, trial["C"], demo_targets.target_angles(W, trial["C"], RATE_HZ)
