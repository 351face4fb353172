"""The bench's prescribed motion and the consistent chain's discrete-gradient passes (doc/model.md s6)."""

from __future__ import annotations

import math

from numba import njit

from ..arc_spring import chord_secant_force, chord_segment
from ..friction import dissipation_rate, friction_force, stribeck_terms
from ..layout import B_AMPLITUDE, B_ANGULAR_FREQ, B_HARMONICS, B_MEAN, B_SERIES, B_WINDUP_RATE
from .workspace import (EL_DG, EL_G, SG_C_TAN, SG_COMP, SG_FORCE, SG_KAPPA, SG_RADIAL, SG_RADIAL_RATE, SG_T_BAR,
                        SG_T_CMP, SG_T_ELEM, SG_TANG, SG_TANG_EL)

FAST = {"contract", "arcp", "nsz"}  # no reassoc (runs must repeat bit for bit), no nnan/ninf (finite checks)
# _nrt=False: no allocation, no reference counting (kernel/step.py)

# consistent formulation: passes of the discrete-gradient step at most, and when they stop
CHORD_PASSES_MAX = 12
CHORD_TOLERANCE = 1e-8  # relative change of the segment forces between passes (energy drift 3.9e-7 vs 2.7e-7 at 1e-11, 1.6 vs 2.1 solves a step)


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def bench_windup(bench, t):
    """The bench's prescribed wind-up theta_p - theta_t and its rate at time t (layout.py)."""
    wf = bench[B_ANGULAR_FREQ]
    windup = bench[B_MEAN] + bench[B_WINDUP_RATE] * t - bench[B_AMPLITUDE] * math.cos(wf * t)
    rate = bench[B_WINDUP_RATE] + bench[B_AMPLITUDE] * wf * math.sin(wf * t)
    for k in range(int(bench[B_HARMONICS])):
        a, b, kw = bench[B_SERIES + 2 * k], bench[B_SERIES + 2 * k + 1], (k + 1) * wf
        c, sn = math.cos(kw * t), math.sin(kw * t)
        windup += a * c + b * sn
        rate += kw * (b * c - a * sn)
    return windup, rate


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def store_segment(seg, col, x_before, x_after, xd_before, xd_after, inv_2r, two_r, cb, sb, kc, cc, unilateral,
                  with_rate):
    """One consistent chain segment at the state (arc_spring.chord_segment) into ``seg``'s column
    ``col``: its force, tangential and radial parts, tangent stiffness and damping, compression.
    ``with_rate``: also the outward push's rate (SG_RADIAL_RATE), which only the midpoint friction
    step reads.  Returns (its elastic force squared, its damping's power, its compression)."""
    f_chord, c_half, s_half, kappa, c_tan, compression, elastic, rate = chord_segment(
        x_before, x_after, xd_before, xd_after, inv_2r, two_r, cb, sb, kc, cc, unilateral)
    seg[SG_KAPPA, col] = kappa
    seg[SG_C_TAN, col] = c_tan
    seg[SG_FORCE, col] = f_chord
    seg[SG_TANG, col] = f_chord * c_half
    seg[SG_TANG_EL, col] = elastic * c_half
    seg[SG_RADIAL, col] = f_chord * s_half
    seg[SG_COMP, col] = compression
    # d/dt (k_c e sin(delta/2)), e' = rate, d(delta/2)/dt = -rate / (2R cos(delta/2)): the outward push's rate
    if with_rate:
        seg[SG_RADIAL_RATE, col] = rate * (kc * s_half - f_chord * inv_2r) if f_chord != 0.0 else 0.0
    return elastic * elastic, (f_chord - elastic) * rate, compression


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def coil_friction(elem, col, na, z, u, mu_s, mu_k, inv_vc, ks, kd):
    """A coil's friction at the state (doc/model.md s2): g(v) and dg/d|v| into ``elem``'s column
    ``col`` (the decay over a step: step.step_rates); returns (f_i, its heat rate)."""
    g, dg = stribeck_terms(u, mu_s, mu_k, inv_vc, ks)
    elem[EL_G, col] = g
    elem[EL_DG, col] = dg
    inv_g = 1.0 / g
    return friction_force(na, z, u, inv_g, ks, kd), dissipation_rate(na, z, u, inv_g, ks, kd)


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def chord_pass(q, v, dv, windup, windup_rate, R, h, drive_order, on_bench, bench, t, seg, inv_2r, two_r, cb, sb, kc,
               J, e0, s0, gap, it):
    """The next pass's segment forces for the step whose solve gave ``dv``: (again, lam).

    ``again`` is True unless converged.  The step's elastic force of each segment is its
    discrete gradient (arc_spring.chord_secant_force) between the start and the end the pass
    predicts: the work then equals the potential's change whatever the kinks inside the step
    (an end lifting off or landing, the torque changing sign), so energy is conserved to the
    passes' tolerance; the forces stay pairwise equal and opposite, so momentum is conserved
    exactly.  Where w changes sign within the step the end forces are split between the flanges
    as max(w, 0) splits its change (``lam``, the pump's share of the end next to element 1).
    The matrix stays the start's tangent: SG_T_CMP adds back what it applies, so that a converged
    pass solves the discrete-gradient step itself.  The damping stays the trapezoid's.
    The chain: J elements from state index 1 + e0, its segments from column s0 of ``seg``, its
    end nodes ``gap`` inside the flange edges (0 for the outer spring; a nested one's phi R / 2,
    kernel/nested.py); ``it`` the turbine's state index.
    """
    rate_end = windup_rate + dv[0] - dv[it]
    if on_bench:  # the update puts the flanges exactly where the bench has them
        windup_end = bench_windup(bench, t + h)[0]
    else:
        windup_end = windup + 0.5 * h * (windup_rate + rate_end)
    if (windup >= 0.0) == (windup_end >= 0.0):
        lam = 1.0 if windup >= 0.0 else 0.0
    else:
        lam = (max(windup_end, 0.0) - max(windup, 0.0)) / (windup_end - windup)
    dv_pump, dv_turb = R * dv[0], R * dv[it]
    x0_start, x0_end = R * max(windup, 0.0) - gap, R * max(windup_end, 0.0) - gap
    dv_before = dv_pump if drive_order else dv_turb
    scale = 0.0
    change = 0.0
    for j in range(J + 1):
        if j < J:
            e = 1 + e0 + j
            x1_start = q[e]
            x1_end = q[e] + 0.5 * h * (2.0 * v[e] + dv[e] - dv_turb)
            dv_after = dv[e]
        else:
            x1_start, x1_end = R * min(windup, 0.0) + gap, R * min(windup_end, 0.0) + gap
            dv_after = dv_turb if drive_order else dv_pump
        col = s0 + j
        force = chord_secant_force(seg[SG_COMP, col], x1_start - x0_start, x1_end - x0_end, inv_2r, two_r, cb, sb, kc,
                                   j == 0 or j == J)
        compensation = seg[SG_TANG, col] - seg[SG_TANG_EL, col] + 0.25 * h * seg[SG_KAPPA, col] * (dv_after - dv_before)
        total = force + compensation
        change = max(change, abs(total - seg[SG_T_ELEM, col]))
        scale = max(scale, abs(total))
        seg[SG_T_ELEM, col] = total
        seg[SG_T_BAR, col] = force
        seg[SG_T_CMP, col] = compensation
        x0_start, x0_end = x1_start, x1_end
        dv_before = dv_after
    return change > CHORD_TOLERANCE * (1.0 + scale), lam
