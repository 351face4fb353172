"""The arc spring as a chain of J coil elements (paper s2.3, s3.1; doc/model.md s1 and s3).

Element i (1..J) has displacement x_i along the arc in the turbine frame; boundary values
x_0 = R (theta_p - theta_t) (pump end plate, next to element 1) and x_{J+1} = 0 (turbine end
plate).  Segment i joins element i-1 and i and carries the compression force
F_i = k (x_{i-1} - x_i) + c (x_{i-1}' - x_i'), i = 1..J+1, with k = (J+1) k_spring.  The
damping c = (J+1) c_spring is the coil's material/grease damping, which the paper leaves out;
without it the chain's modes ring undamped and the model is chaotic (doc/model-implementation.md).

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


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def _small_cos_sin(a):
    """cos a, sin a; Taylor series for |a| < 0.1 (error < 1e-12), the library beyond."""
    if abs(a) < 0.1:
        a2 = a * a
        return (1.0 - a2 * (0.5 - a2 * (1.0 / 24.0 - a2 * (1.0 / 720.0 - a2 / 40320.0))),
                a * (1.0 - a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0 - a2 * (1.0 / 5040.0 - a2 / 362880.0)))))
    return math.cos(a), math.sin(a)


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def chord_compression(x_before, x_after, inv_2r, two_r, cos_half_beta, sin_half_beta):
    """(e, cos(delta/2), sin(delta/2)) of a segment whose nodes sit at arc displacements
    x_before, x_after from places beta apart: delta = beta + (x_after - x_before) / R and
    e = l0 - l = 2R (sin(beta/2) - sin(delta/2)), written without cancellation."""
    ch, sh = _small_cos_sin(0.5 * (x_after - x_before) * inv_2r)  # of (delta - beta) / 4
    cd = 1.0 - 2.0 * sh * sh  # of (delta - beta) / 2
    sd = 2.0 * sh * ch
    cos_half = cos_half_beta * cd - sin_half_beta * sd
    sin_half = sin_half_beta * cd + cos_half_beta * sd
    return -2.0 * two_r * sh * (cos_half_beta * ch - sin_half_beta * sh), cos_half, sin_half


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def chord_segment(x_before, x_after, xd_before, xd_after, inv_2r, two_r, cos_half_beta, sin_half_beta,
                  stiffness, damping, unilateral):
    """One segment of the consistent formulation (doc/model.md s6.3) between two chain nodes.

    The segment stores 1/2 k_c e^2 (``chord_compression``) and pushes both nodes along the
    chord with F = k_c e + c_c e' (``stiffness``, ``damping`` are k_c, c_c).  An end segment
    (``unilateral``) touches a flange edge only: no force across a gap (e <= 0), never a pull.

    Returns (F, cos(delta/2), sin(delta/2), kappa, c_t, e, k_c e or 0 across a gap, e'):
    F cos(delta/2) pushes the node after forward and the one before back, F sin(delta/2) pushes
    each outward; kappa = k_c cos^2 + F sin / (2R) and c_t = c_c cos^2 are the tangent stiffness
    and damping of F cos(delta/2) in x_before - x_after.
    """
    compression, cos_half, sin_half = chord_compression(x_before, x_after, inv_2r, two_r, cos_half_beta, sin_half_beta)
    rate = cos_half * (xd_before - xd_after)
    if unilateral and compression <= 0.0:
        return 0.0, cos_half, sin_half, 0.0, 0.0, compression, 0.0, rate
    elastic = stiffness * compression
    force = elastic + damping * rate
    if unilateral and force < 0.0:  # the plate cannot pull the coil back
        return 0.0, cos_half, sin_half, 0.0, 0.0, compression, elastic, rate
    return (force, cos_half, sin_half, stiffness * cos_half * cos_half + force * sin_half * inv_2r,
            damping * cos_half * cos_half, compression, elastic, rate)


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def chord_secant_force(e0, gap_start, gap_end, inv_2r, two_r, cos_half_beta, sin_half_beta, stiffness, unilateral):
    """The discrete gradient of a segment's potential over a step: -(phi(d1) - phi(d0)) / (d1 - d0).

    ``gap_start``, ``gap_end`` are d = x_after - x_before at the step's start and end, ``e0``
    the compression at the start (``chord_compression``, computed once a step); phi is
    1/2 k_c e^2 (an end segment: 1/2 k_c max(0, e)^2).  Applied as the step's mean tangential
    force it makes the step's work equal the potential's change exactly, kinks and all (contact,
    lift-off), so a frictionless, undamped chain conserves energy to the solver's tolerance.
    Both halves of the quotient are written without cancellation: 1/2 k_c (e0 + e1) cos(m) sinc(u).
    """
    e1, _, _ = chord_compression(0.0, gap_end, inv_2r, two_r, cos_half_beta, sin_half_beta)
    if unilateral and (e0 <= 0.0 or e1 <= 0.0):
        if e0 <= 0.0 and e1 <= 0.0:
            return 0.0
        step = gap_end - gap_start  # not 0: e changed sign
        p0 = e0 * e0 if e0 > 0.0 else 0.0
        p1 = e1 * e1 if e1 > 0.0 else 0.0
        return -0.5 * stiffness * (p1 - p0) / step
    u = (gap_end - gap_start) * 0.5 * inv_2r  # half the change of delta/2
    if abs(u) < 0.1:
        u2 = u * u
        sinc = 1.0 - u2 * (1.0 / 6.0 - u2 * (1.0 / 120.0 - u2 * (1.0 / 5040.0 - u2 / 362880.0)))
    else:
        sinc = math.sin(u) / u
    cm, sm = _small_cos_sin((gap_start + gap_end) * 0.5 * inv_2r)
    return 0.5 * stiffness * (e0 + e1) * (cos_half_beta * cm - sin_half_beta * sm) * sinc
