"""Extended Dahl friction between a coil element and its guide (paper Eq. 5, MODEL.md s2).

    z'   = v (1 - sign(v) z / g(v))  =  v - r(v) z,   r(v) = |v| / g(v)
    g(v) = ((mu_s - mu_k) exp(-|v| / V_c) + mu_k) / K_s
    f    = -|N| (K_s z + K_d z')

v is the element's sliding velocity on the guide (x_i' in the turbine frame), z the bristle
state in metres, K_s in 1/m and K_d in s/m.  The relaxation rate r reaches 1e5 1/s, so z is
never stepped explicitly: the integrator, z1 = (z0 + h v1) / (1 + h r),
which is L-stable and exact in steady sliding (z = sign(v) g).  With r held, z1 and the
friction force are linear in the end velocity v1 with a negative slope; the integrator
iterates r (Picard) until it agrees with v1.
"""

from __future__ import annotations

import math

from numba import njit

FAST = {"contract", "arcp", "reassoc", "nsz"}  # no nnan/ninf: finite checks must stay exact


@njit(cache=True, error_model="numpy", fastmath=FAST)
def steady_deflection(v, mu_s, mu_k, stribeck_velocity, bristle_stiffness):
    """g(v) in metres: bristle deflection in steady sliding (the Stribeck curve over K_s)."""
    return ((mu_s - mu_k) * math.exp(-abs(v) / stribeck_velocity) + mu_k) / bristle_stiffness


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def inverse_steady_deflection(v, mu_s, mu_k, inv_stribeck_velocity, bristle_stiffness):
    """1 / g(v) in 1/m, with the constant reciprocal 1 / V_c precomputed (hot loop)."""
    return bristle_stiffness / ((mu_s - mu_k) * math.exp(-abs(v) * inv_stribeck_velocity) + mu_k)


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def bristle_rate(z, v, inv_g):
    """z' of Eq. 5 at the state (z, v), given 1 / g(v)."""
    return v - abs(v) * z * inv_g


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def friction_force(normal_force_abs, z, v, inv_g, bristle_stiffness, bristle_damping):
    """f = -|N| (K_s z + K_d z') at the state (z, v), in N (Eq. 5)."""
    return -normal_force_abs * (bristle_stiffness * z + bristle_damping * bristle_rate(z, v, inv_g))


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def bristle_step(rate, h):
    """(E, phi) of the exact step of z' = v1 - r z with r and v1 held over h:

    z1 = E z0 + phi v1,  E = exp(-r h),  phi = (1 - E) / r  (-> h as r -> 0).
    Exact in steady sliding and in stick, L-stable for any r h.
    """
    a = rate * h
    if a < 1e-3:  # series: 1 - E loses digits here
        return 1.0 - a * (1.0 - 0.5 * a), h * (1.0 - a * (0.5 - a / 6.0))
    e = math.exp(-a)
    return e, (1.0 - e) / rate


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def stepped_friction(normal_force_abs, z0, decay, phi, h, bristle_stiffness, bristle_damping):
    """Friction over a step, linear in the end velocity: f(v1) = c + s v1, with s <= 0.

    z1 = E z0 + phi v1 (`bristle_step`) and f = -|N| (K_s z1 + K_d (z1 - z0) / h): the force at
    the end of the step, implicit in v1 and so L-stable for the stiff bristle (|N| K_s >> k).
    """
    gain = normal_force_abs * (bristle_stiffness + bristle_damping / h)
    const = -gain * decay * z0 + normal_force_abs * bristle_damping * z0 / h
    return const, -gain * phi


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def dissipation_rate(normal_force_abs, z, v, inv_g, bristle_stiffness, bristle_damping):
    """Heat from one element's friction at constant |N|, in W (MODEL.md s2):

    -f v - d/dt(1/2 |N| K_s z^2) = |N| K_s z^2 |v| / g + |N| K_d z' v.
    """
    return normal_force_abs * (
        bristle_stiffness * z * z * abs(v) * inv_g + bristle_damping * bristle_rate(z, v, inv_g) * v
    )


def steady_friction_coefficient(v, mu_s, mu_k, stribeck_velocity):
    """mu(v) = |f| / |N| in steady sliding: the Stribeck curve K_s g(v)."""
    return (mu_s - mu_k) * math.exp(-abs(v) / stribeck_velocity) + mu_k
