"""The ball's flight after release (bpy-free): from the hand's release position and velocity.

Without drag (the default) the flight is the closed-form parabola
p(t) = p0 + v0 t + g t^2 / 2 with g = (0, 0, -9.81) m/s^2 (z up, the arm models' and
Blender's convention). With ``drag`` (a :class:`Drag`), the quadratic air drag
F = -1/2 rho C_d A |v| v is integrated with ``scipy.integrate.solve_ivp`` (RK45, event at the
landing height). Landing = the first time the ball comes down through ``land_z_m`` (m).
"""

import math
from dataclasses import dataclass

import numpy as np

from ..errors import SynergistError

G_M_S2 = 9.81


@dataclass(frozen=True)
class Drag:
    """Quadratic drag: ball mass (kg), diameter (m), drag coefficient, air density (kg/m^3).
    Defaults: a baseball (0.145 kg, 0.074 m, C_d 0.35, 1.2 kg/m^3)."""

    mass_kg: float = 0.145
    diameter_m: float = 0.074
    cd: float = 0.35
    rho_kg_m3: float = 1.2

    def k_per_m(self):
        """Drag constant k (1/m): acceleration = -k |v| v."""
        area = math.pi * (0.5 * self.diameter_m) ** 2
        return 0.5 * self.rho_kg_m3 * self.cd * area / self.mass_kg


@dataclass
class Flight:
    """Landing point (3,) m, time of flight (s), apex height (m) and the sampled path."""

    landing_m: np.ndarray
    time_s: float
    apex_m: float
    t: np.ndarray
    path_m: np.ndarray


def _vec(x, what):
    x = np.asarray(x, dtype=float)
    if x.shape != (3,) or not np.all(np.isfinite(x)):
        raise SynergistError(f"ballistics: {what} {np.asarray(x).tolist()!r} is not 3 finite numbers (m, m/s)")
    return x


def positions(p0, v0, t, g=G_M_S2):
    """Drag-free positions (n x 3) m at times ``t`` (n,) s after leaving ``p0`` (m) with ``v0`` (m/s)."""
    t = np.asarray(t, dtype=float).ravel()[:, None]
    return np.asarray(p0, dtype=float) + np.asarray(v0, dtype=float) * t + 0.5 * np.array([0.0, 0.0, -g]) * t ** 2


def landing_time(p0, v0, land_z_m=0.0, g=G_M_S2):
    """Time (s) at which the drag-free ball first comes down through z = ``land_z_m`` (m)
    (the later root of z(t) = land_z_m); NaN if it never gets there (apex below it)."""
    p0, v0 = _vec(p0, "release position"), _vec(v0, "release velocity")
    a, b, c = -0.5 * g, v0[2], p0[2] - land_z_m
    disc = b * b - 4 * a * c
    if disc < 0:
        return float("nan")
    t = (-b - math.sqrt(disc)) / (2 * a)  # a < 0: this is the larger root
    return float(t) if t >= 0 else float("nan")


def flight(p0, v0, land_z_m=0.0, drag=None, g=G_M_S2, samples=50):
    """The flight from release position ``p0`` (m) with velocity ``v0`` (m/s) to the landing
    height ``land_z_m`` (m). ``drag`` None (default) or a :class:`Drag`. Returns a :class:`Flight`.
    Raises SynergistError if the ball never comes down through that height."""
    p0, v0 = _vec(p0, "release position"), _vec(v0, "release velocity")
    if drag is None:
        t_land = landing_time(p0, v0, land_z_m, g)
        if not np.isfinite(t_land):
            raise SynergistError(f"ballistics: the ball released at height {p0[2]:.3f} m with vertical speed "
                                 f"{v0[2]:.3f} m/s never comes down through z = {land_z_m:.3f} m")
        t = np.linspace(0.0, t_land, samples)
        path = positions(p0, v0, t, g)
        t_apex = min(max(v0[2] / g, 0.0), t_land)
        apex = p0[2] + v0[2] * t_apex - 0.5 * g * t_apex ** 2
        return Flight(landing_m=path[-1].copy(), time_s=float(t_land), apex_m=float(apex), t=t, path_m=path)
    from scipy.integrate import solve_ivp

    k = drag.k_per_m()

    def rhs(_, y):
        v = y[3:]
        return np.concatenate([v, -k * np.linalg.norm(v) * v + np.array([0.0, 0.0, -g])])

    def down(_, y):
        return y[2] - land_z_m

    down.terminal, down.direction = True, -1
    t_max = 2.0 * (abs(v0[2]) / g + math.sqrt(2.0 * max(p0[2] - land_z_m, 0.0) / g) + np.linalg.norm(v0) / g) + 1.0
    sol = solve_ivp(rhs, (0.0, t_max), np.concatenate([p0, v0]), events=down, rtol=1e-9, atol=1e-10,
                    dense_output=True)
    if not sol.t_events[0].size:
        raise SynergistError(f"ballistics: the ball released at height {p0[2]:.3f} m never comes down through "
                             f"z = {land_z_m:.3f} m")
    t_land = float(sol.t_events[0][0])
    t = np.linspace(0.0, t_land, samples)
    path = sol.sol(t)[:3].T
    return Flight(landing_m=sol.y_events[0][0][:3].copy(), time_s=t_land, apex_m=float(path[:, 2].max()),
                  t=t, path_m=path)


def landing_point(p0, v0, land_z_m=0.0):
    """Drag-free landing point (3,) m at height ``land_z_m``, NaN where never reached;
    vectorised: ``p0``, ``v0`` (..., 3)."""
    p0, v0 = np.asarray(p0, dtype=float), np.asarray(v0, dtype=float)
    a, b, c = -0.5 * G_M_S2, v0[..., 2], p0[..., 2] - land_z_m
    disc = b * b - 4 * a * c
    t = (-b - np.sqrt(np.where(disc >= 0, disc, np.nan))) / (2 * a)
    t = np.where(t >= 0, t, np.nan)
    out = p0 + v0 * t[..., None]
    out[..., 2] = land_z_m
    return np.where(np.isfinite(t)[..., None], out, np.nan)
