"""Release features (Eq 3.3-3.4) and feature vectors (Eq 3.1-3.2)."""

import numpy as np
import pytest
from scipy.special import erf

from synergist.analysis import kinematics
from synergist.errors import SynergistError


def _throw(rate_hz=100.0, t_peak=0.8, v_peak=9.0, T=150):
    # hand moving along +x with a bell-shaped speed, rising in z linearly (0.5 m/s)
    t = np.arange(T) / rate_hz
    sigma = 0.08
    # x(t) = integral of a Gaussian speed v_peak exp(-(t - t_peak)^2 / (2 sigma^2))
    x = v_peak * sigma * np.sqrt(np.pi / 2) * (1 + erf((t - t_peak) / (sigma * np.sqrt(2))))
    z = 1.2 + 0.5 * t
    return t, np.stack([x, np.zeros(T), z], axis=1)


def test_release_finds_the_speed_peak():
    t, p = _throw()
    rel = kinematics.release(p, 100.0, subject_height_m=1.8)
    assert rel.index == 80 and rel.t_rel_s == pytest.approx(0.8)
    # speed = sqrt(vx^2 + vz^2) with vz = 0.5 m/s (central differences: 1 % error)
    assert rel.v_mps == pytest.approx(np.hypot(9.0, 0.5), rel=0.01)
    assert rel.h_ratio == pytest.approx((1.2 + 0.5 * 0.8) / 1.8)


def test_release_bridges_occluded_frames():
    _, p = _throw()
    p[40:45] = np.nan
    rel = kinematics.release(p, 100.0, subject_height_m=1.8)
    assert rel.index == 80


def test_release_rejects_bad_input():
    _, p = _throw()
    with pytest.raises(SynergistError, match="height"):
        kinematics.release(p, 100.0, subject_height_m=0.0)
    with pytest.raises(SynergistError, match="T x 3"):
        kinematics.release(p[:, :2], 100.0, subject_height_m=1.8)


def test_feature_vectors_are_means():
    R = kinematics.Release
    rel = {"2m": [R(0, 0, 6.0, 1.0, 1.8), R(0, 0, 8.0, 1.2, 2.0)],
           "7m": [R(0, 0, 10.0, 1.1, 1.9), R(0, 0, 12.0, 1.3, 2.1)]}
    f = kinematics.feature_vector(rel, ["2m", "7m"])
    assert f["vector"] == pytest.approx([7.0, 11.0, 1.1, 1.2])
    assert f["v_sd"]["2m"] == pytest.approx(np.std([6.0, 8.0], ddof=1))
    g = kinematics.feature_vector(rel | {"2m": [R(0, 0, 9.0, 1.0, 1.8)] * 2}, ["2m", "7m"])
    all_ = kinematics.feature_vector_all([f, g], ["2m", "7m"])
    assert all_["vector"] == pytest.approx([8.0, 11.0, 1.05, 1.2])
