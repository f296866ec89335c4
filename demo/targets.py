"""The demo's target kinematics: the planted synergies simulated through the default arm.

``demo/data.py`` writes these angles into ground_truth.json (and derives the
markers from them), so the demo's targets are exactly reachable by the simulation: driving
the default model with the planted W and C reproduces them, and parameter adaptation
(sim/thesis/adapt.py) from perturbed parameters has a known optimum.
"""

import json

import numpy as np

from ..sim.thesis import description, model, simulate

_CACHE = {}  # description JSON -> compiled model


def _model(desc):
    key = json.dumps(desc, sort_keys=True)
    if key not in _CACHE:
        _CACHE.clear()
        _CACHE[key] = model.build_model(desc)
    return _CACHE[key]


def target_angles(W, C, rate_hz=100.0, desc=None):
    """Joint angles (T x 3) rad of shoulder, elbow, wrist from simulating a = W C (W 6 x N,
    C N x T at ``rate_hz`` Hz) through ``desc`` (default: ``description.default_description()``),
    starting at rest in the static pose that the first sample's activations hold
    (``simulate.equilibrium``), so ``simulate(model, a, q0=q[0])`` reproduces q exactly."""
    desc = desc or description.default_description()
    m = _model(desc)
    a = simulate.activations_from_synergies(W, C)
    q0 = simulate.equilibrium(m, a[0])
    return np.array(simulate.simulate(m, a, rate_hz=rate_hz, q0=q0).q)
