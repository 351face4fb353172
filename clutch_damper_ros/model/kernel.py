"""The compiled integrator: one fixed step costs O(J).

Scheme (README, "Integrator"):

* Mechanics: the trapezoidal rule, linearised once per step (a W-method).  In generalised
  coordinates with absolute element positions y_i = x_i + R theta_t, so that the frame term
  m R alpha_t of MODEL.md s1 is exact and the mass matrix diagonal,

      [M + h^2/4 K + h/2 C - h J_f] dv = h [Q(q0, v0) - h/2 K v0 + f(v0)]

  with K, C the tangent stiffness and damping, Q the exact smooth forces at the start of the
  step and f the friction of the step (below).  Linear springs and dampers are integrated as
  by the trapezoidal rule: second order, free of numerical damping.
* Friction (MODEL.md s2): for a velocity held over the step, z' = v (1 - sign(v) z / g) is
  solved exactly (friction.stepped_friction) and the force taken at the step's end, implicit
  in the end velocity: L-stable for the stiff bristle (|N| K_s >> k) and for relaxation rates
  |v| / g ~ 1e5 1/s, exact in steady sliding.  It enters the solve linearised about the
  velocity at the start of the step.  Where the solved end velocity has the other sign (the
  coil reverses across the stick/slip kink at v = 0, where no tangent is a good model) a second
  pass uses the secant through both ends (``friction_passes`` = 2), unless the first pass was
  already within ``friction_tolerance`` mu_s |N|.  N_i and cos(gamma_i/2) are taken at the
  start of the step.
* The linear system is tridiagonal over pump + elements, bordered by the turbine (spring to
  element J, friction reactions of all elements), coupled to the constant 5x5 driveline
  block: one Thomas sweep with two right-hand sides and a Sherman-Morrison update.

Energy ledger: input and road work are exact for the held inputs (torque times angle step);
dissipation and redirection powers are integrated by the trapezoidal rule from the state, so
the ledger's closure is a genuine check of the integration, converging as the step shrinks.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

FAST = {"contract", "arcp", "nsz"}  # no reassoc (runs must repeat bit for bit), no nnan/ninf (finite checks)

from .arc_spring import half_angle_cos_sin, normal_force, segment_force
from .friction import dissipation_rate, friction_force, held_rate_step, sliding_terms, stepped_friction
from .layout import (
    B_AMPLITUDE, B_ANGULAR_FREQ, B_MEAN, B_ON, B_SPEED,
    IN_DIFF_OFFSET, IN_ENGINE_TORQUE, IN_EXTRA_RESISTANCE, IN_GEARBOX_TORQUE, IN_OVERALL_RATIO, IN_WHEEL_TORQUE,
    L_BRISTLE, L_FRICTION_HEAT, L_FRICTION_WORK, L_INPUT_WORK, L_KINETIC, L_POTENTIAL,
    L_REDIRECTION_WORK, L_ROAD_WORK, L_VISCOUS_DISSIPATION, N_LEDGER,
    P_BETA, P_BRISTLE_DAMPING, P_BRISTLE_STIFFNESS, P_C_DRIVE_SHAFT, P_C_TURBINE_SHAFT, P_C_TYRE,
    P_DISCRETE, P_ELEMENT_MASS, P_I_GEARBOX, P_I_PUMP, P_I_TURBINE, P_I_VEHICLE, P_I_WHEEL,
    P_K_DRIVE_SHAFT, P_K_TURBINE_SHAFT, P_K_TYRE, P_MU_K, P_MU_S, P_FRICTION_PASSES, P_FRICTION_TOL,
    P_RADIUS, P_SEGMENT_DAMPING, P_SEGMENT_STIFFNESS, P_SPRINGS, P_STRIBECK_VELOCITY,
    S_MAX_ITERATIONS, S_SOLVES, S_PEAK_TIME, S_PEAK_TORQUE, S_STEPS, S_SECOND_PASSES,
)
from .powertrain import road_resistance_torque, shaft_torques, wind_up_coupling

# ledger array: N_LEDGER values, then the trapezoid's memory of the previous state's powers
LEDGER_SIZE = N_LEDGER + 6
_LG_READY = N_LEDGER
_LG_VISC, _LG_FRIC, _LG_REDIR, _LG_HEAT, _LG_DRIVE = N_LEDGER + 1, N_LEDGER + 2, N_LEDGER + 3, N_LEDGER + 4, N_LEDGER + 5

STATUS_OK = 0
STATUS_DIVERGED = 1


def new_ledger() -> np.ndarray:
    return np.zeros(LEDGER_SIZE)


@njit(cache=True, error_model="numpy", fastmath=FAST)
def invert_small(a, n, out):
    """out = inverse of the n x n matrix a (Gauss-Jordan with partial pivoting); a is destroyed."""
    for i in range(n):
        for j in range(n):
            out[i, j] = 1.0 if i == j else 0.0
    for col in range(n):
        piv = col
        for row in range(col + 1, n):
            if abs(a[row, col]) > abs(a[piv, col]):
                piv = row
        if piv != col:
            for j in range(n):
                a[col, j], a[piv, j] = a[piv, j], a[col, j]
                out[col, j], out[piv, j] = out[piv, j], out[col, j]
        inv = 1.0 / a[col, col]
        for j in range(n):
            a[col, j] *= inv
            out[col, j] *= inv
        for row in range(n):
            if row != col:
                factor = a[row, col]
                if factor != 0.0:
                    for j in range(n):
                        a[row, j] -= factor * a[col, j]
                        out[row, j] -= factor * out[col, j]


@njit(cache=True, error_model="numpy", fastmath=FAST)
def solve_bordered(lo, di, up, bcol, brow, dinv, delta, rhs, nc, out, cp, y, w):
    """Solve [[T, b e1^T], [e1 c^T, D0 + delta e1 e1^T]] x = rhs.

    T (nc x nc) is tridiagonal: pump + elements.  The border couples them to the turbine, the
    first unknown of the 5 x 5 driveline block, whose constant part D0 is given as its inverse
    ``dinv``; the turbine's diagonal change ``delta`` (and the Schur complement of T) enters by
    Sherman-Morrison, so a step costs O(nc) + 25 multiplications.
    """
    inv = 1.0 / di[0]
    cp[0] = up[0] * inv
    y[0] = rhs[0] * inv
    w[0] = bcol[0] * inv
    for i in range(1, nc):
        den = 1.0 / (di[i] - lo[i] * cp[i - 1])
        cp[i] = up[i] * den
        y[i] = (rhs[i] - lo[i] * y[i - 1]) * den
        w[i] = (bcol[i] - lo[i] * w[i - 1]) * den
    for i in range(nc - 2, -1, -1):
        y[i] -= cp[i] * y[i + 1]
        w[i] -= cp[i] * w[i + 1]
    corr_d = 0.0
    corr_r = 0.0
    for i in range(nc):
        corr_d += brow[i] * w[i]
        corr_r += brow[i] * y[i]
    delta -= corr_d
    r0 = rhs[nc] - corr_r
    # x = D^-1 r with D = D0 + delta e1 e1^T
    u0 = dinv[0, 0] * r0
    for b in range(1, 5):
        u0 += dinv[0, b] * rhs[nc + b]
    scale = delta * u0 / (1.0 + delta * dinv[0, 0])
    for a in range(5):
        acc = dinv[a, 0] * r0
        for b in range(1, 5):
            acc += dinv[a, b] * rhs[nc + b]
        out[nc + a] = acc - scale * dinv[a, 0]
    xt = out[nc]
    for i in range(nc):
        out[i] = y[i] - w[i] * xt


@njit(cache=True, error_model="numpy", fastmath=FAST)
def advance(q, v, z, t0, step_offset, n_steps, h, p, inputs, bench, record_every, record_last,
            rec_t, rec_q, rec_v, rec_z, rec_normal, rec_friction, rec_torque, rec_ledger, rec_start,
            ledger, stats):
    """Integrate ``n_steps`` fixed steps of size h from time t0 with inputs held.

    q, v (J+6) and z (J) are updated in place (layout.py).  The state at the start of every
    step whose global index (step_offset + s) is a multiple of ``record_every`` (0: none) is
    written to the record arrays from row ``rec_start``; the final state too if ``record_last``.
    rec_torque columns: damper torque pump side, turbine side, engine torque (N*m).
    Returns (rows written, status); on divergence the state is left at the last finite step.
    """
    J = z.shape[0]
    n = J + 6
    nc = J + 1
    it = J + 1
    ig, il, ir, ic = J + 2, J + 3, J + 4, J + 5
    R = p[P_RADIUS]
    ns = p[P_SPRINGS]
    k = p[P_SEGMENT_STIFFNESS]
    c_seg = p[P_SEGMENT_DAMPING]
    m = p[P_ELEMENT_MASS]
    beta = p[P_BETA]
    mu_s, mu_k, vc = p[P_MU_S], p[P_MU_K], p[P_STRIBECK_VELOCITY]
    ks, kd = p[P_BRISTLE_STIFFNESS], p[P_BRISTLE_DAMPING]
    discrete = p[P_DISCRETE] != 0.0 and J > 0
    frictional = discrete and mu_s > 0.0
    passes_max = int(p[P_FRICTION_PASSES])
    passes_tol = p[P_FRICTION_TOL]
    te = inputs[IN_ENGINE_TORQUE]
    extra = inputs[IN_EXTRA_RESISTANCE]
    ratio = inputs[IN_OVERALL_RATIO]
    offset = inputs[IN_DIFF_OFFSET]
    t_gear_extra = inputs[IN_GEARBOX_TORQUE]
    t_wheel_extra = inputs[IN_WHEEL_TORQUE]
    on_bench = bench[B_ON] != 0.0
    a4 = 0.25 * h * h
    a2 = 0.5 * h
    k_eff = a4 * k + a2 * c_seg  # a segment's share of h^2/4 K + h/2 C
    cb = math.cos(0.5 * beta)
    sb = math.sin(0.5 * beta)
    inv_4r = 0.25 / R
    inv_vc = 1.0 / vc
    inv_r = 1.0 / R

    seg = np.zeros(J + 1)
    seg_mid = np.zeros(J + 1)
    ch = np.ones(J)
    nabs = np.zeros(J)
    fr = np.zeros(J)
    gg = np.zeros(J)
    dgg = np.zeros(J)
    ee = np.zeros(J)
    u_lin = np.zeros(J)
    u_end = np.zeros(J)
    held = np.zeros(J, dtype=np.bool_)
    held_decay = np.zeros(J)
    held_phi = np.zeros(J)
    f_lin = np.zeros(J)
    df_lin = np.zeros(J)
    # cap on df/dv: Stribeck's negative slope must never empty a diagonal
    df_cap = 0.5 * m / h
    z_new = np.zeros(J)
    rhs = np.zeros(n)
    dv = np.zeros(n)
    lo = np.zeros(nc)
    di = np.zeros(nc)
    up = np.zeros(nc)
    bcol = np.zeros(nc)
    brow = np.zeros(nc)
    cp = np.zeros(nc)
    ys = np.zeros(nc)
    ws = np.zeros(nc)
    rhs_d = np.zeros(5)

    # constant driveline block: mass, stiffness and damping of (t, g, l, r, c)
    kd_mat = np.zeros((5, 5))
    cd_mat = np.zeros((5, 5))
    dmat = np.zeros((5, 5))
    dinv = np.zeros((5, 5))
    masses = np.array([p[P_I_TURBINE], p[P_I_GEARBOX], p[P_I_WHEEL], p[P_I_WHEEL], p[P_I_VEHICLE]])
    links = ((0, 1, p[P_K_TURBINE_SHAFT], p[P_C_TURBINE_SHAFT]), (2, 4, p[P_K_TYRE], p[P_C_TYRE]),
             (3, 4, p[P_K_TYRE], p[P_C_TYRE]))
    for a, b, stiff, damp in links:
        for mat, coef in ((kd_mat, stiff), (cd_mat, damp)):
            mat[a, a] += coef
            mat[b, b] += coef
            mat[a, b] -= coef
            mat[b, a] -= coef
    if ratio != 0.0:
        for wheel in (2, 3):
            for mat, coef in ((kd_mat, p[P_K_DRIVE_SHAFT]), (cd_mat, p[P_C_DRIVE_SHAFT])):
                mat[1, 1] += coef / (ratio * ratio)
                mat[1, wheel] -= coef / ratio
                mat[wheel, 1] -= coef / ratio
                mat[wheel, wheel] += coef
    for a in range(5):
        for b in range(5):
            dmat[a, b] = a4 * kd_mat[a, b] + a2 * cd_mat[a, b]
        dmat[a, a] += masses[a]
    if on_bench:  # pump and turbine prescribed, driveline idle: identity rows
        for a in range(5):
            for b in range(5):
                dmat[a, b] = 1.0 if a == b else 0.0
    invert_small(dmat, 5, dinv)

    rows = 0
    status = STATUS_OK
    until_record = (record_every - step_offset % record_every) % record_every if record_every > 0 else -1
    for s in range(n_steps + 1):
        t = t0 + s * h
        # ---------------- the state at the start of the step (MODEL.md s1-3) ---------------
        vt = v[it]
        windup = q[0] - q[it]
        windup_rate = v[0] - vt
        t_couple, k_couple, c_couple, e_couple = wind_up_coupling(windup, windup_rate, p)
        sum_f = 0.0
        p_fric = 0.0
        p_heat = 0.0
        p_redir = 0.0
        ke_el = 0.0
        e_bristle = 0.0
        e_chain = 0.0
        p_coil = 0.0
        if discrete:
            x_before = R * windup  # x_0, pump end plate
            xd_before = R * windup_rate
            for i in range(J):
                x_i = q[1 + i]
                x_after = q[2 + i] if i < J - 1 else 0.0
                xd_i = v[1 + i]
                xd_after = v[2 + i] if i < J - 1 else 0.0
                elastic = k * (x_before - x_i)
                e_chain += elastic * elastic
                seg[i] = segment_force(x_before, x_i, xd_before, xd_i, k, c_seg)
                p_coil += c_seg * (xd_before - xd_i) * (xd_before - xd_i)
                ch[i], sh_i = half_angle_cos_sin(x_before, x_after, inv_4r, cb, sb)
                seg_next = segment_force(x_i, x_after, xd_i, xd_after, k, c_seg)
                x_before = x_i
                xd_before = xd_i
                u = v[1 + i]
                wabs = u + R * vt
                nf = normal_force(m, inv_r, R * vt, u, sh_i, seg[i], seg_next)
                nabs[i] = nf
                na = abs(nf)
                if frictional:
                    if s == 0:  # afterwards the solve leaves them for the current velocity
                        gg[i], dgg[i], ee[i] = sliding_terms(u, h, mu_s, mu_k, inv_vc, ks)
                    inv_g = 1.0 / gg[i]
                    f = friction_force(na, z[i], u, inv_g, ks, kd)
                    p_heat += dissipation_rate(na, z[i], u, inv_g, ks, kd)
                else:
                    f = 0.0
                fr[i] = f
                sum_f += f
                p_fric -= f * u
                p_redir += (1.0 - ch[i]) * (seg[i] - seg_next) * wabs
                ke_el += wabs * wabs
                e_bristle += na * z[i] * z[i]
            seg[J] = segment_force(x_before, 0.0, xd_before, 0.0, k, c_seg)
            e_chain += k * x_before * k * x_before
            p_coil += c_seg * xd_before * xd_before
            t_pump = ns * R * seg[0] + t_couple
            t_turb = ns * R * (seg[J] - sum_f) + t_couple
        else:
            t_pump = t_couple
            t_turb = t_couple
        t_ts, t_lds, t_rds, t_tl, t_tr, e_shaft, p_shaft = shaft_torques(
            q[it], q[ig], q[il], q[ir], q[ic], vt, v[ig], v[il], v[ir], v[ic], ratio, offset, p)
        t_road = road_resistance_torque(v[ic], extra, p)
        if t_pump > stats[S_PEAK_TORQUE]:
            stats[S_PEAK_TORQUE] = t_pump
            stats[S_PEAK_TIME] = t

        # ---------------- ledger (trapezoid over the step just ended) ----------------------
        p_visc = c_couple * windup_rate * windup_rate + ns * p_coil + (0.0 if on_bench else p_shaft)
        p_drive = t_pump * v[0] - t_turb * vt
        if ledger[_LG_READY] != 0.0 and s > 0:
            ledger[L_VISCOUS_DISSIPATION] += a2 * (ledger[_LG_VISC] + p_visc)
            ledger[L_FRICTION_WORK] += a2 * (ledger[_LG_FRIC] + ns * p_fric)
            ledger[L_REDIRECTION_WORK] += a2 * (ledger[_LG_REDIR] + ns * p_redir)
            ledger[L_FRICTION_HEAT] += a2 * (ledger[_LG_HEAT] + ns * p_heat)
            if on_bench:
                ledger[L_INPUT_WORK] += a2 * (ledger[_LG_DRIVE] + p_drive)
        ledger[_LG_READY] = 1.0
        ledger[_LG_VISC] = p_visc
        ledger[_LG_FRIC] = ns * p_fric
        ledger[_LG_REDIR] = ns * p_redir
        ledger[_LG_HEAT] = ns * p_heat
        ledger[_LG_DRIVE] = p_drive
        e_damper = (ns * e_chain / (2.0 * k) if discrete else 0.0) + e_couple
        if on_bench:  # the drives supply the inertias' energy: keep only the damper's own
            ledger[L_KINETIC] = 0.5 * ns * m * ke_el
            ledger[L_POTENTIAL] = e_damper
        else:
            ledger[L_KINETIC] = 0.5 * (
                p[P_I_PUMP] * v[0] * v[0] + ns * m * ke_el + p[P_I_TURBINE] * vt * vt
                + p[P_I_GEARBOX] * v[ig] * v[ig] + p[P_I_WHEEL] * (v[il] * v[il] + v[ir] * v[ir])
                + p[P_I_VEHICLE] * v[ic] * v[ic])
            ledger[L_POTENTIAL] = e_damper + e_shaft
        ledger[L_BRISTLE] = 0.5 * ns * ks * e_bristle

        # ---------------- record -----------------------------------------------------------
        due = until_record == 0
        if record_every > 0:
            until_record = record_every - 1 if due else until_record - 1
        if (s < n_steps and due) or (s == n_steps and record_last):
            row = rec_start + rows
            if row < rec_t.shape[0]:
                rec_t[row] = t
                rec_q[row, :] = q
                rec_v[row, :] = v
                rec_z[row, :] = z
                rec_normal[row, :] = nabs
                rec_friction[row, :] = fr
                rec_torque[row, 0] = t_pump
                rec_torque[row, 1] = t_turb
                rec_torque[row, 2] = te
                rec_ledger[row, :] = ledger[:N_LEDGER]
                rows += 1
        if s == n_steps:
            break

        # ---------------- the linear system's fixed parts -----------------------------------
        # Spring forces extrapolated half a step, F+ = F + h/2 dF/dt: the trapezoid's
        # Q(q0) - h/2 K v0 for the chain (absolute element velocities w_i = x_i' + R w_t).
        if discrete:
            w_before = R * v[0]
            for i in range(J):
                w_i = v[1 + i] + R * vt
                seg_mid[i] = seg[i] + a2 * k * (w_before - w_i)
                w_before = w_i
            seg_mid[J] = seg[J] + a2 * k * (w_before - R * vt)
        # pump row
        chain_pump = ns * k_eff * R * R if discrete else 0.0
        rhs_pump = te - t_couple - a2 * (k_couple * windup_rate)
        if discrete:
            rhs_pump -= ns * R * seg_mid[0]
        # driveline rows: h (Q - h/2 K v) over (t, g, l, r, c)
        q_t = t_couple - t_ts + a2 * k_couple * windup_rate
        if discrete:
            q_t += ns * R * seg_mid[J]
        gen_g = t_ts - ((t_lds + t_rds) / ratio if ratio != 0.0 else 0.0)
        gen_d0 = q_t
        for a in range(5):
            acc = 0.0
            for b in range(5):
                acc += kd_mat[a, b] * v[it + b]
            if a == 0:
                rhs_d[a] = h * (gen_d0 - a2 * acc)
            elif a == 1:
                rhs_d[a] = h * (gen_g + t_gear_extra - a2 * acc)
            elif a == 2:
                rhs_d[a] = h * (t_lds - t_tl + t_wheel_extra - a2 * acc)
            elif a == 3:
                rhs_d[a] = h * (t_rds - t_tr + t_wheel_extra - a2 * acc)
            else:
                rhs_d[a] = h * (t_tl + t_tr - t_road - a2 * acc)

        # ---------------- assemble and solve; a second pass where a coil reverses ------------
        if frictional:
            for i in range(J):
                u_lin[i] = v[1 + i]
                held[i] = False
                f_lin[i], df_lin[i], z_new[i] = stepped_friction(
                    abs(nabs[i]), z[i], u_lin[i], h, gg[i], dgg[i], ee[i], ks, kd)
        iterations = 0
        while True:
            iterations += 1
            # A = M + h^2/4 K + h/2 C - h J_f with the friction as f(v1) = f0 + slope (v1 - v0)
            di[0] = p[P_I_PUMP] + a4 * k_couple + a2 * c_couple + chain_pump
            up[0] = -ns * k_eff * R if discrete else 0.0
            bcol[0] = -a4 * k_couple - a2 * c_couple
            brow[0] = bcol[0]
            rhs[0] = h * rhs_pump
            jf_tt = 0.0
            qf_t = 0.0
            for i in range(J):
                row = 1 + i
                coef = ns * ch[i] * k_eff
                jf = 0.0
                f0 = 0.0
                if frictional:
                    if held[i]:
                        na = abs(nabs[i])
                        gain = na * (ks + kd / h)
                        slope = -gain * held_phi[i]
                        f0 = -gain * (held_decay[i] * z[i] + held_phi[i] * v[row]) + na * kd * z[i] / h
                    else:
                        slope = min(df_lin[i], df_cap)
                        f0 = f_lin[i] + slope * (v[row] - u_lin[i])
                    jf = ns * slope
                di[row] = ns * m + 2.0 * coef - h * jf
                lo[row] = -coef * (R if i == 0 else 1.0)
                up[row] = -coef if i < J - 1 else 0.0
                bcol[row] = h * R * jf - (coef * R if i == J - 1 else 0.0)
                brow[row] = h * R * jf - (ns * R * k_eff if i == J - 1 else 0.0)
                rhs[row] = h * ns * (ch[i] * (seg_mid[i] - seg_mid[i + 1]) + f0)
                jf_tt += R * R * jf
                qf_t -= R * ns * f0
            delta = a4 * k_couple + a2 * c_couple + chain_pump - h * jf_tt
            for a in range(5):
                rhs[it + a] = rhs_d[a]
            rhs[it] += h * qf_t
            if on_bench:
                wf = bench[B_ANGULAR_FREQ]
                di[0] = 1.0
                up[0] = 0.0
                bcol[0] = 0.0
                rhs[0] = bench[B_SPEED] + bench[B_AMPLITUDE] * wf * math.sin(wf * (t + h)) - v[0]
                for a in range(5):
                    rhs[it + a] = 0.0
                rhs[it] = bench[B_SPEED] - vt
                delta = 0.0
                for i in range(nc):
                    brow[i] = 0.0
            solve_bordered(lo, di, up, bcol, brow, dinv, delta, rhs, nc, dv, cp, ys, ws)
            if not frictional:
                break
            dvt = R * dv[it]  # turbine speed change as a guide velocity
            reversed_coil = False
            for i in range(J):
                u1 = v[1 + i] + dv[1 + i] - dvt
                u_end[i] = u1  # the update uses these very bits: calls of any length agree
                gg[i], dgg[i], ee[i] = sliding_terms(u1, h, mu_s, mu_k, inv_vc, ks)
                if held[i]:  # force and bristle state from the same linear model
                    z_new[i] = held_decay[i] * z[i] + held_phi[i] * u1
                    continue
                f1, df1, z1 = stepped_friction(abs(nabs[i]), z[i], u1, h, gg[i], dgg[i], ee[i], ks, kd)
                z_new[i] = z1
                if u1 * u_lin[i] < 0.0 and iterations < passes_max:
                    # the coil reversed across the stick/slip kink at v = 0, where the exact step
                    # is S-shaped in v and tangents overshoot: next pass, the linear rate-held
                    # model with the rate of the reversed motion
                    na = abs(nabs[i])
                    err = abs(f1 - (f_lin[i] + min(df_lin[i], df_cap) * (u1 - u_lin[i]))) / (mu_s * na + 1e-12)
                    if err > passes_tol:
                        held[i] = True
                        held_decay[i], held_phi[i] = held_rate_step(abs(u1) / gg[i], h)
                        reversed_coil = True
                u_lin[i] = u1
                f_lin[i] = f1
                df_lin[i] = df1
            if not reversed_coil:
                break
            stats[S_SECOND_PASSES] += 1
        stats[S_STEPS] += 1
        stats[S_SOLVES] += iterations
        if iterations > stats[S_MAX_ITERATIONS]:
            stats[S_MAX_ITERATIONS] = iterations

        # ---------------- update (trapezoidal positions) -----------------------------------
        total = 0.0
        for i in range(n):
            total += dv[i]
        if not math.isfinite(total):
            status = STATUS_DIVERGED
            break
        q0_pump = q[0]
        q0_vehicle = q[ic]
        q0_gear, q0_left, q0_right = q[ig], q[il], q[ir]
        v_pump = v[0] + dv[0]
        q[0] += a2 * (v[0] + v_pump)
        v[0] = v_pump
        for i in range(J):
            u_new = u_end[i] if frictional else v[1 + i] + dv[1 + i] - R * dv[it]
            q[1 + i] += a2 * (v[1 + i] + u_new)
            v[1 + i] = u_new
            z[i] = z_new[i]
        for a in range(5):
            v_a = v[it + a] + dv[it + a]
            q[it + a] += a2 * (v[it + a] + v_a)
            v[it + a] = v_a
        if on_bench:
            t1 = t + h
            wf = bench[B_ANGULAR_FREQ]
            q[it] = bench[B_SPEED] * t1
            v[it] = bench[B_SPEED]
            q[0] = q[it] + bench[B_MEAN] - bench[B_AMPLITUDE] * math.cos(wf * t1)
            v[0] = bench[B_SPEED] + bench[B_AMPLITUDE] * wf * math.sin(wf * t1)
        else:
            ledger[L_INPUT_WORK] += te * (q[0] - q0_pump) + t_gear_extra * (q[ig] - q0_gear)
            ledger[L_INPUT_WORK] += t_wheel_extra * (q[il] - q0_left + q[ir] - q0_right)
            ledger[L_ROAD_WORK] += t_road * (q[ic] - q0_vehicle)
    return rows, status
