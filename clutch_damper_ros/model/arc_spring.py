"""The arc spring as a chain of J coil elements (paper s2.3, s3.1; MODEL.md s1 and s3).

Element i (1..J) has displacement x_i along the arc in the turbine frame; boundary values
x_0 = R (theta_p - theta_t) (pump end plate, next to element 1) and x_{J+1} = 0 (turbine end
plate).  Segment i joins element i-1 and i and carries the compression force
F_i = k (x_{i-1} - x_i) + c (x_{i-1}' - x_i'), i = 1..J+1, with k = (J+1) k_spring.  The
damping c = (J+1) c_spring is the coil's material/grease damping, which the paper leaves out;
without it the chain's modes ring undamped and the model is chaotic (README, "Model").

The functions are scalar and inlined into the kernel's element loop.
"""

from __future__ import annotations

import math

from numba import njit

FAST = {"contract", "arcp", "nsz"}  # no reassoc (runs must repeat bit for bit), no nnan/ninf (finite checks)


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def segment_force(x_before, x_after, xd_before, xd_after, stiffness, damping):
    """F = k (x_{i-1} - x_i) + c (x_{i-1}' - x_i'), in N (compression positive)."""
    return stiffness * (x_before - x_after) + damping * (xd_before - xd_after)


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def half_angle_cos_sin(x_before, x_after, inv_4r, cos_half_beta, sin_half_beta):
    """cos and sin of gamma_i / 2, gamma_i = beta + (x_{i+1} - x_{i-1}) / (2R) (Eq. 4 restated).

    The deformation part d = (x_{i+1} - x_{i-1}) / (4R) is small; cos/sin(beta/2 + d) go by the
    addition theorem with a Taylor series in d (error < 1e-12 for |d| < 0.1), math.cos beyond.
    """
    d = (x_after - x_before) * inv_4r
    if abs(d) < 0.1:
        d2 = d * d
        cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0 - d2 / 40320.0)))
        sd = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 * (1.0 / 5040.0 - d2 / 362880.0))))
    else:
        cd = math.cos(d)
        sd = math.sin(d)
    return cos_half_beta * cd - sin_half_beta * sd, sin_half_beta * cd + cos_half_beta * sd


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def normal_force(element_mass, inv_radius, guide_speed, sliding_velocity, sin_half, f_in, f_out):
    """N_i = m (R w_t + x_i')^2 / R + sin(gamma_i/2) (F_i + F_{i+1}) (Eq. 3 restated), in N.

    ``guide_speed`` is R w_t.  N >= 0: contact on the outer (upper) guide; N < 0: inner (lower).
    """
    speed = guide_speed + sliding_velocity
    return element_mass * speed * speed * inv_radius + sin_half * (f_in + f_out)
