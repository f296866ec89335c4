"""MuJoCo's muscle model vs the thesis's Hill model (Eq 2.3), and the length mapping (bpy-free).

Thesis (Eq 2.3, pennation neglected, Eq 2.4): the muscle force (N, tension > 0) is

    f_m = [ f_p(l) + a f_l(l) f_v(l') ] f_0

with l the normalised muscle length and l' its rate. The arm's muscles are MuJoCo
``<muscle>`` actuators on fixed tendons; MuJoCo computes exactly that structure
(``mju_muscleGain`` and ``mju_muscleBias``; actuator force = gain * act + bias, negative
because a muscle pulls), with these choices, in this module's notation:

* normalised length ``l = l_m / l_o`` (l_o the optimal fibre length; the tendon is rigid,
  Eq 4.4, so only the fibre changes length). MuJoCo derives it from the actuator (tendon)
  length L, its ``lengthrange`` [L0, L1] and ``range`` [R0, R1]:
  ``L_opt = (L1 - L0) / (R1 - R0)`` and ``l = R0 + (L - L0) / L_opt``. This model never lets
  the compiler compute lengthrange: :func:`lengthrange` inverts the mapping so that
  ``L_opt = l_o`` and, at the rest angle q_r, ``l = l_mr / l_o`` (Eq 4.5 at q = q_r).
* normalised velocity ``V = L' / (l_o vmax)`` (vmax in l_o/s; L' = -r q', Eq 4.6),
  V < 0 shortening.
* f_l = FL(l): a bell of four quadratic pieces, FL(1) = 1 (peak at the optimal length),
  FL = 0 outside [lmin, lmax], FL = 1/2 at a = (lmin + 1)/2 and at b = (1 + lmax)/2.
* f_v = FV(V): 0 for V <= -1 (shortening at vmax), (V + 1)^2 for -1 < V <= 0 (FV(0) = 1,
  isometric), fvmax - (y - V)^2 / y for 0 < V <= y = fvmax - 1, then fvmax (eccentric plateau).
* f_p = FP(l): 0 for l <= 1, fpmax (l - 1)^2 / (2 (b - 1)^2) up to b, then linear,
  fpmax (1/2 + (l - b)/(b - 1)). So the rest angle q_r (thesis: "where passive torque is
  zero") has zero passive force whenever l_mr <= l_o.
* activation: MuJoCo's first-order dynamics act' = (u - act) / tau with
  tau = tau_act (0.5 + 1.5 act) when u > act, else tau_deact / (0.5 + 1.5 act): Eq 2.5 with
  tau_ne = 0 and activation-dependent time constants; u is the excitation (ctrl, in [0, 1]).

The muscle's joint torque is Eq 4.7: tau = f_m r (fixed-tendon coefficient = -r, so a
flexor, r > 0, shortens on flexion, Eq 4.3, and its tension gives a positive torque).
The helper functions below are a plain re-implementation of these formulas for tests and
plots; the simulation itself only uses MuJoCo.
"""

import numpy as np

from ...errors import SynergistError


def lengthrange(l_o, l_mr, L_rest, rng=(0.75, 1.05)):
    """MuJoCo ``lengthrange`` [L0, L1] (m) giving optimal length ``l_o`` (m) and normalised
    length ``l_mr / l_o`` at the actuator length ``L_rest`` (m) of the rest angle.

    Inverts ``L_opt = (L1 - L0)/(R1 - R0)``, ``l = R0 + (L - L0)/L_opt`` with L_opt = l_o.
    For a fixed tendon of coefficient -r, L_rest = -r q_r.
    """
    r0, r1 = float(rng[0]), float(rng[1])
    if not (l_o > 0 and l_mr > 0 and r1 > r0):
        raise SynergistError(f"muscle lengthrange: l_o {l_o!r} m, l_mr {l_mr!r} m must be > 0 and range {rng!r} increasing")
    L0 = L_rest - l_mr + r0 * l_o
    return (L0, L0 + l_o * (r1 - r0))


def normalised_length(L, lr, rng=(0.75, 1.05)):
    """MuJoCo's normalised muscle length for actuator length ``L`` (m) and lengthrange ``lr`` (m)."""
    L_opt = (lr[1] - lr[0]) / (rng[1] - rng[0])
    return rng[0] + (np.asarray(L, dtype=float) - lr[0]) / L_opt


def fiber_length(q, l_mr, r, q_r):
    """Thesis Eq 4.5 without the tendon: muscle length (m) at joint angle ``q`` (rad)."""
    return l_mr - r * (np.asarray(q, dtype=float) - q_r)


def force_length(l, lmin=0.5, lmax=1.6):
    """FL(l): MuJoCo's active force-length curve (dimensionless, peak 1 at l = 1)."""
    l = np.asarray(l, dtype=float)
    a, b = 0.5 * (lmin + 1), 0.5 * (1 + lmax)
    out = np.zeros_like(l)
    m = (l >= lmin) & (l <= a)
    out[m] = 0.5 * ((l[m] - lmin) / (a - lmin)) ** 2
    m = (l > a) & (l <= 1)
    out[m] = 1 - 0.5 * ((1 - l[m]) / (1 - a)) ** 2
    m = (l > 1) & (l <= b)
    out[m] = 1 - 0.5 * ((l[m] - 1) / (b - 1)) ** 2
    m = (l > b) & (l <= lmax)
    out[m] = 0.5 * ((lmax - l[m]) / (lmax - b)) ** 2
    return out


def force_velocity(V, fvmax=1.2):
    """FV(V): MuJoCo's force-velocity curve, V in units of vmax (V < 0 shortening)."""
    V = np.asarray(V, dtype=float)
    y = fvmax - 1
    return np.where(V <= -1, 0.0, np.where(V <= 0, (V + 1) ** 2,
                    np.where(V <= y, fvmax - (y - V) ** 2 / y, fvmax)))


def force_passive(l, lmax=1.6, fpmax=1.3):
    """FP(l): MuJoCo's passive force-length curve (dimensionless, 0 below l = 1)."""
    l = np.asarray(l, dtype=float)
    b = 0.5 * (1 + lmax)
    return np.where(l <= 1, 0.0, np.where(l <= b, fpmax * 0.5 * ((l - 1) / (b - 1)) ** 2,
                    fpmax * (0.5 + (l - b) / (b - 1))))


def hill_force(act, l, V, F0, curve=None):
    """Eq 2.3 in MuJoCo's curves: tension f_m = (FP(l) + act FL(l) FV(V)) F0 (N, >= 0).

    ``l`` normalised length (l_o units), ``V`` normalised velocity (vmax l_o/s units),
    ``curve`` a dict like ``description.MUSCLE_CURVE`` (lmin, lmax, fpmax, fvmax).
    """
    c = {"lmin": 0.5, "lmax": 1.6, "fpmax": 1.3, "fvmax": 1.2, **(curve or {})}
    return F0 * (force_passive(l, c["lmax"], c["fpmax"])
                 + np.asarray(act, dtype=float) * force_length(l, c["lmin"], c["lmax"]) * force_velocity(V, c["fvmax"]))


def activation_rate(u, act, tau_act=0.01, tau_deact=0.04):
    """MuJoCo's d(act)/dt (1/s) for excitation ``u`` and activation ``act`` (module doc)."""
    u, act = np.clip(u, 0, 1), np.clip(act, 0, 1)
    tau = np.where(u > act, tau_act * (0.5 + 1.5 * act), tau_deact / (0.5 + 1.5 * act))
    return (u - act) / tau
