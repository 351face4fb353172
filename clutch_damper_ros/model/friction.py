"""Extended Dahl friction between a coil element and its guide (paper Eq. 5, doc/model.md s2).

    z'   = v (1 - sign(v) z / g(v))
    g(v) = ((mu_s - mu_k) exp(-|v| / V_c) + mu_k) / K_s
    f    = -|N| (K_s z + K_d z')

v is the element's sliding velocity on the guide (x_i' in the turbine frame), z the bristle
state in metres, K_s in 1/m and K_d in s/m.  The relaxation rate |v| / g reaches 1e5 1/s, so z
is never stepped explicitly: `stepped_friction` solves the z equation exactly for a velocity
held over the step and gives the force at the step's end with its derivative in the end
velocity, which the integrator linearises (kernel/step.py).
"""

from __future__ import annotations

import math

from numba import njit

FAST = {"contract", "arcp", "nsz"}  # no reassoc (runs must repeat bit for bit), no nnan/ninf (finite checks)


@njit(cache=True, error_model="numpy", fastmath=FAST)
def steady_deflection(v, mu_s, mu_k, stribeck_velocity, bristle_stiffness):
    """g(v) in metres: bristle deflection in steady sliding (the Stribeck curve over K_s)."""
    return ((mu_s - mu_k) * math.exp(-abs(v) / stribeck_velocity) + mu_k) / bristle_stiffness


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def bristle_rate(z, v, inv_g):
    """z' of Eq. 5 at the state (z, v), given 1 / g(v)."""
    return v - abs(v) * z * inv_g


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def friction_force(normal_force_abs, z, v, inv_g, bristle_stiffness, bristle_damping):
    """f = -|N| (K_s z + K_d z') at the state (z, v), in N (Eq. 5)."""
    return -normal_force_abs * (bristle_stiffness * z + bristle_damping * bristle_rate(z, v, inv_g))


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def stribeck_terms(v, mu_s, mu_k, inv_stribeck_velocity, bristle_stiffness):
    """(g, dg/d|v|) at sliding velocity v.  A flat Stribeck curve (mu_s == mu_k) needs no
    exponential."""
    if mu_s == mu_k:
        return mu_k / bristle_stiffness, 0.0
    decay = math.exp(-abs(v) * inv_stribeck_velocity)
    g = ((mu_s - mu_k) * decay + mu_k) / bristle_stiffness
    return g, -(mu_s - mu_k) * decay * inv_stribeck_velocity / bristle_stiffness


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def sliding_terms(v, h, mu_s, mu_k, inv_stribeck_velocity, bristle_stiffness):
    """(g, dg/d|v|, E) at sliding velocity v for a step h, E = exp(-|v| h / g)."""
    speed = abs(v)
    g, dg = stribeck_terms(v, mu_s, mu_k, inv_stribeck_velocity, bristle_stiffness)
    a = speed * h / g
    return g, dg, (math.exp(-a) if a < 40.0 else 0.0)


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def midpoint_sliding_terms(u0, u1, h, mu_s, mu_k, inv_stribeck_velocity, bristle_stiffness):
    """(g, dg/du1 along u1's sign, E) for ``stepped_friction`` over a step whose velocity goes
    from u0 to u1 (``integrator.friction_step: midpoint``): g at the step's mean velocity, the
    ramp's midpoint (u0 + u1) / 2, or, where v changes sign, the midpoint u1 / 2 of the part
    after the reversal (as ``bristle_along_ramp``); E = exp(-|u1| h / g).  The held step's
    force then carries g's mean over the step, not its end value: second order in h while the
    coil slides, and the same L-stable step where it sticks."""
    mean = 0.5 * (u0 + u1) if u0 * u1 >= 0.0 else 0.5 * u1
    g, dg = stribeck_terms(mean, mu_s, mu_k, inv_stribeck_velocity, bristle_stiffness)
    a = abs(u1) * h / g
    return g, 0.5 * dg, (math.exp(-a) if a < 40.0 else 0.0)


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def held_rate_step(rate, h):
    """(E, phi) with z_end = E z0 + phi v: z' = v - r z solved exactly with the rate r held.

    Linear in v for any r (no kink), and equal to ``stepped_friction`` at v where r = |v| / g(v):
    its slope phi there bounds how flat a pass's line may be (kernel/step.py).  E = exp(-r h),
    phi = (1 - E) / r (-> h at r = 0).
    """
    a = rate * h
    if a < 1e-3:  # series: 1 - E loses digits here
        return 1.0 - a * (1.0 - 0.5 * a), h * (1.0 - a * (0.5 - a / 6.0))
    e = math.exp(-a) if a < 40.0 else 0.0
    return e, (1.0 - e) / rate


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def stepped_friction(normal_force_abs, z0, v, h, g, dg, decay, bristle_stiffness, bristle_damping):
    """Friction over a step h that ends at sliding velocity v: (f, df/dv, z_end).

    With v held, z' = v (1 - sign(v) z / g) is linear in z and solved exactly:
    z_end = z_ss + (z0 - z_ss) E, z_ss = sign(v) g, E = exp(-|v| h / g) (`sliding_terms`).
    Exact in steady sliding (the force stays mu |N| however v varies) and in stick.  The force
    is the one at the end of the step, f = -|N| (K_s z_end + K_d (z_end - z0) / h): implicit in
    v, hence L-stable for the stiff bristle (|N| K_s >> k).  df/dv feeds the linearisation; at
    v = 0 the one-sided slopes h (1 -+ z0 / g) are averaged to h.
    """
    gain = normal_force_abs * (bristle_stiffness + bristle_damping / h)
    if v == 0.0:
        return -normal_force_abs * bristle_stiffness * z0, -gain * h, z0
    s = 1.0 if v > 0.0 else -1.0
    z_ss = s * g
    z1 = z_ss + (z0 - z_ss) * decay
    da_dv = s * h * (g - abs(v) * dg) / (g * g)
    dz1_dv = dg * (1.0 - decay) - (z0 - z_ss) * decay * da_dv
    f = -normal_force_abs * (bristle_stiffness * z1 + bristle_damping * (z1 - z0) / h)
    return f, -gain * dz1_dv, z1


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def bristle_after_travel(z0, travel, g):
    """z after sliding a distance ``travel`` (m, signed) with g held: Eq. 5 in the travel s,
    dz/ds = 1 - sign(s) z / g, solved exactly, z = sign(s) g + (z0 - sign(s) g) exp(-|s| / g)."""
    if travel == 0.0:
        return z0
    z_ss = g if travel > 0.0 else -g
    a = abs(travel) / g
    return z_ss + (z0 - z_ss) * (math.exp(-a) if a < 40.0 else 0.0)


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def bristle_along_ramp(z0, u0, u1, h, mu_s, mu_k, inv_stribeck_velocity, bristle_stiffness):
    """z after a step h over which the sliding velocity goes linearly from u0 to u1: the
    trapezoid's path, second order where ``stepped_friction`` (v held at u1) is first.

    The travel h (u0 + u1) / 2 is split where v changes sign (at tau = h u0 / (u0 - u1)), so
    each part slides one way; each is mapped exactly (``bristle_after_travel``) with g at the
    part's mean velocity (a midpoint rule: g varies along the path only with a Stribeck drop).
    The error control compares the two (kernel/control.py).
    """
    if u0 * u1 >= 0.0:
        g = stribeck_terms(0.5 * (u0 + u1), mu_s, mu_k, inv_stribeck_velocity, bristle_stiffness)[0]
        return bristle_after_travel(z0, 0.5 * h * (u0 + u1), g)
    tau = u0 / (u0 - u1) * h
    g0 = stribeck_terms(0.5 * u0, mu_s, mu_k, inv_stribeck_velocity, bristle_stiffness)[0]
    g1 = stribeck_terms(0.5 * u1, mu_s, mu_k, inv_stribeck_velocity, bristle_stiffness)[0]
    z_reversal = bristle_after_travel(z0, 0.5 * u0 * tau, g0)
    return bristle_after_travel(z_reversal, 0.5 * u1 * (h - tau), g1)


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def ramp_reach(z0, u0, u1, h, g_max, inv_g_min):
    """A bound of |bristle_along_ramp(z0, u0, u1, h, ...) - z0|, with no exponential: the travel
    is at most h max(|u0|, |u1|), and along it |dz/ds| <= 1 + |z| / g, where |z| <= max(|z0|,
    g_max) (z relaxes towards +-g) and g >= g_min (``inv_g_min`` = 1 / g_min)."""
    return h * max(abs(u0), abs(u1)) * (1.0 + max(abs(z0), g_max) * inv_g_min)


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def dissipation_rate(normal_force_abs, z, v, inv_g, bristle_stiffness, bristle_damping):
    """Heat from one element's friction at constant |N|, in W (doc/model.md s2):

    -f v - d/dt(1/2 |N| K_s z^2) = |N| K_s z^2 |v| / g + |N| K_d z' v.
    """
    return normal_force_abs * (
        bristle_stiffness * z * z * abs(v) * inv_g + bristle_damping * bristle_rate(z, v, inv_g) * v
    )


def steady_friction_coefficient(v, mu_s, mu_k, stribeck_velocity):
    """mu(v) = |f| / |N| in steady sliding: the Stribeck curve K_s g(v)."""
    return (mu_s - mu_k) * math.exp(-abs(v) / stribeck_velocity) + mu_k
