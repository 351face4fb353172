"""The springs nested in the outer arc spring: their chains in the state's forces and in the step
(model/nested_springs.py, doc/dmf.md).

Each nested spring is a consistent chain (doc/model.md s6) of J_c elements in the same window as
the outer spring, shorter by its free angle phi: its end nodes sit phi / 2 inside the flange
edges the outer spring's ends sit on, and touch them through unilateral end segments.

* **Radial load.**  A nested coil's centrifugal and redirection load N_c presses on the outer
  coils around it, which carry it to the channel: it is added to the N_i of the two outer
  elements either side of its place along the arc, shared linearly (continuous in the state),
  so the outer coils' friction on the channel grows with it.
* **Its own friction.**  A nested coil rubs on the inside of the outer coils with the extended
  Dahl law (doc/model.md s2) at |N_c|.  Its sliding velocity is taken against the guide, not
  against the outer coil it touches: exact where the outer coils stick in the channel (the
  centrifugal lock-up, where this friction matters: it grows with the speed squared), and
  it keeps the step's matrix a tridiagonal chain per spring.  Where the outer coils slide the
  relative velocity is smaller than the one taken, and the reaction acts on the guide instead of
  on the outer coil.
* **In the step.**  Each nested chain is a tridiagonal system coupled to the pump (its end in
  drive, the other in coast) and to the turbine (its other end, and every coil's friction
  reaction).  It is eliminated first: three right-hand sides, a Schur complement on the pump's
  row, the pump-turbine coupling and the turbine's diagonal; the bordered solve then runs as
  without it, and the chain's velocities follow by back-substitution.
"""

from __future__ import annotations

import math

from numba import njit

from ..arc_spring import normal_force
from ..layout import (N_BETA, N_CHORD_DAMPING, N_CHORD_STIFFNESS, N_COILS, N_FREE_ANGLE, N_MASS, NESTED_WIDTH,
                      P_BETA, P_FRICTION_MIDPOINT, P_NESTED, P_NESTED_COUNT)
from .chain import coil_friction, store_segment
from .workspace import (EL_DF_LIN, EL_F_LIN, EL_FR, EL_LOAD, EL_N, EL_N_RATE, EL_U_LIN, SG_C_TAN,
                        SG_K_SEG, SG_KAPPA, SG_RADIAL, SG_RADIAL_RATE, SG_T_BAR, SG_T_CMP, SG_T_ELEM, SG_TANG, SG_TANG_EL,
                        SG_TANG_MID, SY_BCOL, SY_BROW, SY_CP, SY_DI, SY_LO, SY_UP, SY_W, SY_Y)

FAST = {"contract", "arcp", "nsz"}  # no reassoc (runs must repeat bit for bit), no nnan/ninf (finite checks)


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def nested_chain(p, c, J_outer):
    """Chain c's (J_c, phi, m_c, k_c, c_c, cos(beta_c/2), sin(beta_c/2), e0, s0): e0 its first
    element's column (state index 1 + e0), s0 its first segment's column of ``seg``."""
    e0, s0 = J_outer, J_outer + 1
    for before in range(c):
        coils = int(p[P_NESTED + NESTED_WIDTH * before + N_COILS])
        e0 += coils
        s0 += coils + 1
    base = P_NESTED + NESTED_WIDTH * c
    half = 0.5 * p[base + N_BETA]
    return (int(p[base + N_COILS]), p[base + N_FREE_ANGLE], p[base + N_MASS], p[base + N_CHORD_STIFFNESS],
            p[base + N_CHORD_DAMPING], math.cos(half), math.sin(half), e0, s0)


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def nested_forces(q, v, z, p, seg, elem, J_outer, windup, windup_rate, vt, R, frictional, mu_s, mu_k, inv_vc, ks,
                  kd):
    """The nested chains' forces at the state: their segments and coils (``seg``, ``elem``), the
    outer coils' added radial load (elem[EL_LOAD]).  Returns per spring (of the n_s): the
    tangential end forces at the flange edge of the end next to element 1 and of the other
    end, the coils' friction sum, heat rate, sum of m_c w^2, spring energy, coil damping's
    power, sum of |N| z^2."""
    inv_r, inv_2r, two_r = 1.0 / R, 0.5 / R, 2.0 * R
    drive = windup >= 0.0
    first_end = 0.0
    last_end = 0.0
    sum_f = 0.0
    p_heat = 0.0
    ke = 0.0
    energy = 0.0
    p_coil = 0.0
    e_bristle = 0.0
    for i in range(J_outer):
        elem[EL_LOAD, i] = 0.0
    pitch = R * p[P_BETA]
    for c in range(int(p[P_NESTED_COUNT])):
        Jc, phi, mc, kc, cc, cb, sb, e0, s0 = nested_chain(p, c, J_outer)
        gap = 0.5 * R * phi
        x_before = R * windup - gap if drive else -gap
        xd_before = R * windup_rate if drive else 0.0
        e_chain = 0.0
        for j in range(Jc + 1):
            if j < Jc:
                x_after, xd_after = q[1 + e0 + j], v[1 + e0 + j]
            else:
                x_after = gap if drive else R * windup + gap
                xd_after = 0.0 if drive else R * windup_rate
            elastic_2, damping_power, _ = store_segment(
                seg, s0 + j, x_before, x_after, xd_before, xd_after, inv_2r, two_r, cb, sb, kc, cc, j == 0 or j == Jc,
                p[P_FRICTION_MIDPOINT] != 0.0)
            e_chain += elastic_2
            p_coil += damping_power
            x_before, xd_before = x_after, xd_after
        energy += e_chain / (2.0 * kc)
        first_end += seg[SG_TANG, s0]
        last_end += seg[SG_TANG, s0 + Jc]
        # the coils: N_c, their friction, and their load shared onto the outer coils around them
        beta_c = p[P_NESTED + NESTED_WIDTH * c + N_BETA]
        i = 0
        for j in range(Jc):
            col = e0 + j
            u = v[1 + col]
            wabs = u + R * vt
            nf = normal_force(mc, inv_r, R * vt, u, 1.0, seg[SG_RADIAL, s0 + j], seg[SG_RADIAL, s0 + j + 1])
            elem[EL_N, col] = nf
            if p[P_FRICTION_MIDPOINT] != 0.0:  # dN/dt only for the midpoint friction step
                elem[EL_N_RATE, col] = seg[SG_RADIAL_RATE, s0 + j] + seg[SG_RADIAL_RATE, s0 + j + 1]
            na = abs(nf)
            f = 0.0
            if frictional:
                f, heat = coil_friction(elem, col, na, z[col], u, mu_s, mu_k, inv_vc, ks, kd)
                p_heat += heat
            elem[EL_FR, col] = f
            sum_f += f
            ke += mc * wabs * wabs
            e_bristle += na * z[col] * z[col]
            # its place along the arc against the outer elements' (both rise along the chain)
            place = 0.5 * R * phi + R * beta_c * (j + 1) + q[1 + col]
            while i < J_outer - 1 and pitch * (i + 2) + q[2 + i] <= place:
                i += 1
            if J_outer == 1:
                elem[EL_LOAD, 0] += nf
                continue
            at, after = pitch * (i + 1) + q[1 + i], pitch * (i + 2) + q[2 + i] if i < J_outer - 1 else 0.0
            if place <= at or i == J_outer - 1:
                elem[EL_LOAD, i] += nf
            else:
                share = (place - at) / (after - at)
                elem[EL_LOAD, i] += (1.0 - share) * nf
                elem[EL_LOAD, i + 1] += share * nf
    return first_end, last_end, sum_f, p_heat, ke, energy, p_coil, e_bristle


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def nested_mid_forces(v, p, seg, J_outer, windup_rate, drive_dir, R, ns, h):
    """The first pass's segment forces of the nested chains: the linearised trapezoid, as the
    outer chain's (step.solve_and_update)."""
    a2, a4 = 0.5 * h, 0.25 * h * h
    for c in range(int(p[P_NESTED_COUNT])):
        Jc, _, _, _, _, _, _, e0, s0 = nested_chain(p, c, J_outer)
        xd_before = R * windup_rate if drive_dir else 0.0
        for j in range(Jc + 1):
            if j < Jc:
                xd_after = v[1 + e0 + j]
            else:
                xd_after = 0.0 if drive_dir else R * windup_rate
            col = s0 + j
            tang_mid = seg[SG_TANG, col] - a2 * seg[SG_KAPPA, col] * (xd_after - xd_before)
            seg[SG_TANG_MID, col] = tang_mid
            seg[SG_K_SEG, col] = ns * (a4 * seg[SG_KAPPA, col] + a2 * seg[SG_C_TAN, col])
            seg[SG_T_ELEM, col] = tang_mid
            seg[SG_T_BAR, col] = tang_mid
            seg[SG_T_CMP, col] = 0.0
            xd_before = xd_after


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def nested_eliminate(v, p, seg, elem, system, rhs, J_outer, pp, nc, drive_dir, lam, frictional, R, ns, h, delta):
    """Assemble each nested chain's rows and eliminate them onto the pump's row (``pp`` in the
    bordered system), the pump-turbine coupling and the turbine's row (``nc`` in ``rhs``):
    returns the turbine diagonal's change ``delta`` with theirs.  Leaves in the chain's columns
    of ``system`` T^-1 r (SY_Y), T^-1 c_pump (SY_BROW) and T^-1 c_turbine (SY_W) for
    ``nested_back_substitute``."""
    for c in range(int(p[P_NESTED_COUNT])):
        Jc, _, mc, _, _, _, _, e0, s0 = nested_chain(p, c, J_outer)
        jf_sum = 0.0
        f0_sum = 0.0
        first = 1 + e0
        for j in range(Jc):
            col = first + j
            jf = 0.0
            f0 = 0.0
            if frictional:
                slope = elem[EL_DF_LIN, col - 1]
                f0 = elem[EL_F_LIN, col - 1] + slope * (v[col] - elem[EL_U_LIN, col - 1])
                jf = ns * slope
            k_here, k_next = seg[SG_K_SEG, s0 + j], seg[SG_K_SEG, s0 + j + 1]
            on_pump = 0.0
            border = h * R * jf
            if drive_dir:
                if j == 0:
                    on_pump = -k_here * R
                if j == Jc - 1:
                    border -= k_next * R
            else:
                if j == 0:
                    border -= k_here * R
                if j == Jc - 1:
                    on_pump = -k_next * R
            system[SY_DI, col] = ns * mc + k_here + k_next - h * jf
            system[SY_LO, col] = -k_here if j > 0 else 0.0
            system[SY_UP, col] = -k_next if j < Jc - 1 else 0.0
            system[SY_BCOL, col] = border
            system[SY_W, col] = border
            system[SY_BROW, col] = on_pump
            system[SY_Y, col] = h * ns * (seg[SG_T_ELEM, s0 + j] - seg[SG_T_ELEM, s0 + j + 1] + f0)
            jf_sum += R * R * jf
            f0_sum += f0
        k_pump = seg[SG_K_SEG, s0] if drive_dir else seg[SG_K_SEG, s0 + Jc]
        k_turb = seg[SG_K_SEG, s0 + Jc] if drive_dir else seg[SG_K_SEG, s0]
        system[SY_DI, pp] += k_pump * R * R
        delta += k_turb * R * R - h * jf_sum
        rhs[nc] -= h * R * ns * f0_sum
        t_bar_0, t_bar_j = seg[SG_T_BAR, s0], seg[SG_T_BAR, s0 + Jc]
        cmp_0, cmp_j = seg[SG_T_CMP, s0], seg[SG_T_CMP, s0 + Jc]
        ends = -lam * t_bar_0 + (1.0 - lam) * t_bar_j
        rhs[pp] += h * ns * R * (ends + (-cmp_0 if drive_dir else cmp_j))
        ends = -(1.0 - lam) * t_bar_0 + lam * t_bar_j
        rhs[nc] += h * ns * R * (ends + (cmp_j if drive_dir else -cmp_0))
        # Thomas over the chain, three right-hand sides: r (SY_Y), c_pump (SY_BROW), c_turbine (SY_W)
        inv = 1.0 / system[SY_DI, first]
        system[SY_CP, first] = system[SY_UP, first] * inv
        system[SY_Y, first] *= inv
        system[SY_BROW, first] *= inv
        system[SY_W, first] *= inv
        for j in range(1, Jc):
            col = first + j
            lo = system[SY_LO, col]
            den = 1.0 / (system[SY_DI, col] - lo * system[SY_CP, col - 1])
            system[SY_CP, col] = system[SY_UP, col] * den
            system[SY_Y, col] = (system[SY_Y, col] - lo * system[SY_Y, col - 1]) * den
            system[SY_BROW, col] = (system[SY_BROW, col] - lo * system[SY_BROW, col - 1]) * den
            system[SY_W, col] = (system[SY_W, col] - lo * system[SY_W, col - 1]) * den
        for j in range(Jc - 2, -1, -1):
            col = first + j
            cp = system[SY_CP, col]
            system[SY_Y, col] -= cp * system[SY_Y, col + 1]
            system[SY_BROW, col] -= cp * system[SY_BROW, col + 1]
            system[SY_W, col] -= cp * system[SY_W, col + 1]
        # the Schur complement: c^T T^-1 [r, c_pump, c_turbine]; c_pump has one entry, at the
        # coil next to the pump
        at = first if drive_dir else first + Jc - 1
        c_pump = -seg[SG_K_SEG, s0] * R if drive_dir else -seg[SG_K_SEG, s0 + Jc] * R
        pump_turb = c_pump * system[SY_W, at]
        system[SY_DI, pp] -= c_pump * system[SY_BROW, at]
        system[SY_BCOL, pp] -= pump_turb
        system[SY_BROW, pp] -= pump_turb
        rhs[pp] -= c_pump * system[SY_Y, at]
        tt = 0.0
        tr = 0.0
        for j in range(Jc):
            col = first + j
            tt += system[SY_BCOL, col] * system[SY_W, col]
            tr += system[SY_BCOL, col] * system[SY_Y, col]
        delta -= tt
        rhs[nc] -= tr
    return delta


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def nested_back_substitute(dv, p, system, J_outer, it):
    """The nested coils' velocity changes from the pump's and the turbine's (``nested_eliminate``)."""
    d_pump, d_turb = dv[0], dv[it]
    for c in range(int(p[P_NESTED_COUNT])):
        Jc, _, _, _, _, _, _, e0, _ = nested_chain(p, c, J_outer)
        for j in range(Jc):
            col = 1 + e0 + j
            dv[col] = system[SY_Y, col] - system[SY_BROW, col] * d_pump - system[SY_W, col] * d_turb


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def nested_bench_work(dv, p, seg, J_outer, it, pp_first, lam, pump_step, turb_step, R):
    """On the bench, what the drives' angle steps give the nested chains' ends (per spring), as
    step.solve_and_update books the outer chain's."""
    work = 0.0
    for c in range(int(p[P_NESTED_COUNT])):
        Jc, _, _, _, _, _, _, e0, s0 = nested_chain(p, c, J_outer)
        node_first = R * dv[0] if pp_first else R * dv[it]
        node_last = R * dv[it] if pp_first else R * dv[0]
        last = s0 + Jc
        damp_first = seg[SG_TANG, s0] - seg[SG_TANG_EL, s0] - 0.5 * seg[SG_C_TAN, s0] * (dv[1 + e0] - node_first)
        damp_last = seg[SG_TANG, last] - seg[SG_TANG_EL, last] - 0.5 * seg[SG_C_TAN, last] * (node_last - dv[e0 + Jc])
        t_bar_0, t_bar_j = seg[SG_T_BAR, s0], seg[SG_T_BAR, last]
        on_pump = -lam * t_bar_0 + (1.0 - lam) * t_bar_j + (-damp_first if pp_first else damp_last)
        on_turb = -(1.0 - lam) * t_bar_0 + lam * t_bar_j + (damp_last if pp_first else -damp_first)
        work += on_pump * pump_step + on_turb * turb_step
    return work
