"""Ballistic flight of the ball after release (sim/ballistics.py)."""

import math

import numpy as np
import pytest

from synergist.errors import SynergistError
from synergist.sim import ballistics


def test_drag_free_range_is_the_textbook_one():
    v = 12.0
    d = np.array([math.cos(math.radians(45)), 0.0, math.sin(math.radians(45))])
    f = ballistics.flight([0.0, 0.0, 0.0], v * d, land_z_m=0.0)
    assert f.landing_m[0] == pytest.approx(v * v / 9.81, rel=1e-12)
    assert f.time_s == pytest.approx(2 * v * d[2] / 9.81, rel=1e-12)
    assert f.apex_m == pytest.approx((v * d[2]) ** 2 / (2 * 9.81), rel=1e-12)
    assert f.path_m[0].tolist() == [0.0, 0.0, 0.0] and f.path_m[-1][2] == pytest.approx(0.0, abs=1e-12)


def test_landing_from_a_height_and_vectorised_landing_point():
    p0, v0 = np.array([0.5, -0.2, 1.8]), np.array([20.0, 1.0, 2.0])
    f = ballistics.flight(p0, v0, land_z_m=0.3)
    t = f.time_s
    assert p0[2] + v0[2] * t - 0.5 * 9.81 * t * t == pytest.approx(0.3, abs=1e-12)
    many = ballistics.landing_point(np.stack([p0, p0]), np.stack([v0, -v0]), land_z_m=0.3)
    assert np.allclose(many[0], f.landing_m)
    assert many[1][0] < p0[0]  # thrown backwards lands behind


def test_drag_shortens_the_flight_and_vanishing_drag_gives_the_parabola():
    p0, v0 = [0.0, 0.0, 1.8], [35.0, 0.0, 3.0]
    plain = ballistics.flight(p0, v0)
    dragged = ballistics.flight(p0, v0, drag=ballistics.Drag())
    assert dragged.landing_m[0] < 0.95 * plain.landing_m[0]
    tiny = ballistics.flight(p0, v0, drag=ballistics.Drag(cd=1e-9))
    assert np.allclose(tiny.landing_m, plain.landing_m, atol=1e-5)


def test_a_ball_that_never_comes_down_to_the_height_is_refused():
    with pytest.raises(SynergistError, match="never comes down through z = 3.000 m"):
        ballistics.flight([0.0, 0.0, 1.0], [5.0, 0.0, 1.0], land_z_m=3.0)
    with pytest.raises(SynergistError, match="release velocity"):
        ballistics.flight([0.0, 0.0, 1.0], [5.0, 0.0])
    assert np.all(np.isnan(ballistics.landing_point([0.0, 0.0, 1.0], [5.0, 0.0, 1.0], 3.0)))
