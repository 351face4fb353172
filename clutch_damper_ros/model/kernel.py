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
friction work is the impulse the solve applied times the step's mean sliding velocity; viscous
dissipation, friction heat and the paper's redirection power are integrated by the trapezoidal
rule from the state, so the ledger's closure is a genuine check of the integration, converging
as the step shrinks.

Formulations (``arc_spring.formulation``): the paper's chain of MODEL.md s1 (pump at element 1,
turbine at element J, both ends bilateral) or the consistent one of s6 (the ends on whichever
flange edges reach further in, unilateral end segments, forces from a chord potential with
the exact tangent stiffness).  In coast the pump pushes element J, so the tridiagonal order
becomes elements 1..J, pump.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

FAST = {"contract", "arcp", "nsz"}  # no reassoc (runs must repeat bit for bit), no nnan/ninf (finite checks)

from .arc_spring import chord_secant_force, chord_segment, half_angle_cos_sin, normal_force, segment_force
from .friction import dissipation_rate, friction_force, held_rate_step, sliding_terms, stepped_friction
from .layout import (
    B_AMPLITUDE, B_ANGULAR_FREQ, B_HARMONICS, B_MEAN, B_ON, B_SERIES, B_SPEED, B_TURBINE_OFFSET, B_WINDUP_RATE,
    IN_DIFF_OFFSET, IN_ENGINE_TORQUE, IN_EXTRA_RESISTANCE, IN_GEARBOX_TORQUE, IN_OVERALL_RATIO, IN_WHEEL_TORQUE,
    L_BRISTLE, L_FRICTION_HEAT, L_FRICTION_WORK, L_INPUT_WORK, L_KINETIC, L_POTENTIAL,
    L_REDIRECTION_WORK, L_ROAD_WORK, L_VISCOUS_DISSIPATION, LIFT_GAP_M, N_LEDGER,
    P_BETA, P_CHORD_DAMPING, P_CHORD_STIFFNESS, P_CONSISTENT, P_BRISTLE_DAMPING, P_BRISTLE_STIFFNESS, P_C_DRIVE_SHAFT, P_C_TURBINE_SHAFT, P_C_TYRE,
    P_DISCRETE, P_ELEMENT_MASS, P_I_GEARBOX, P_I_PUMP, P_I_TURBINE, P_I_VEHICLE, P_I_WHEEL,
    P_K_DRIVE_SHAFT, P_K_TURBINE_SHAFT, P_K_TYRE, P_MU_K, P_MU_S, P_FRICTION_PASSES, P_FRICTION_TOL,
    P_PULSE_COUNT, P_RADIUS, P_SEGMENT_DAMPING, P_SEGMENT_STIFFNESS, P_SPRINGS, P_STRIBECK_VELOCITY,
    S_LIFTED_FIRST_END, S_LIFTED_LAST_END, S_MAX_ITERATIONS, S_MIN_TIME, S_MIN_TORQUE, S_SOLVES,
    S_PEAK_TIME, S_PEAK_TORQUE, S_STEPS, S_SECOND_PASSES,
)
from .powertrain import engine_pulsation_torque, road_resistance_torque, shaft_torques, wind_up_coupling

# ledger array: N_LEDGER values, then the trapezoid's memory of the previous state's powers
LEDGER_SIZE = N_LEDGER + 5
_LG_READY = N_LEDGER
_LG_VISC, _LG_REDIR, _LG_HEAT, _LG_DRIVE = N_LEDGER + 1, N_LEDGER + 2, N_LEDGER + 3, N_LEDGER + 4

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


# consistent formulation: passes of the discrete-gradient step at most, and when they stop
CHORD_PASSES_MAX = 12
CHORD_TOLERANCE = 1e-8  # relative change of the segment forces between passes (energy drift 3.9e-7 vs 2.7e-7 at 1e-11, 1.6 vs 2.1 solves a step)


@njit(cache=True, error_model="numpy", fastmath=FAST)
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


@njit(cache=True, error_model="numpy", fastmath=FAST)
def chord_pass(q, v, dv, windup, windup_rate, R, h, drive_order, on_bench, bench, t, tang, tang_el, comp_start, kappa,
               t_elem, t_bar, t_cmp, lam_box, inv_2r, two_r, cb, sb, kc):
    """The next pass's segment forces for the step whose solve gave ``dv``; True unless converged.

    The step's elastic force of each segment is its discrete gradient (arc_spring.chord_secant_force)
    between the start and the end the pass predicts: the work then equals the potential's
    change whatever the kinks inside the step (an end lifting off or landing, the torque
    changing sign), so energy is conserved to the passes' tolerance; the forces stay pairwise
    equal and opposite, so momentum is conserved exactly.  Where w changes sign within the step
    the end forces are split between the flanges as max(w, 0) splits its change (lam).  The
    matrix stays the start's tangent: t_cmp adds back what it applies, so that a converged pass
    solves the discrete-gradient step itself.  The damping stays the trapezoid's.
    """
    J = tang.shape[0] - 1
    it = J + 1
    rate_end = windup_rate + dv[0] - dv[it]
    if on_bench:  # the update puts the flanges exactly where the bench has them
        windup_end = bench_windup(bench, t + h)[0]
    else:
        windup_end = windup + 0.5 * h * (windup_rate + rate_end)
    if (windup >= 0.0) == (windup_end >= 0.0):
        lam = 1.0 if windup >= 0.0 else 0.0
    else:
        lam = (max(windup_end, 0.0) - max(windup, 0.0)) / (windup_end - windup)
    lam_box[0] = lam
    dv_pump, dv_turb = R * dv[0], R * dv[it]
    x0_start, x0_end = R * max(windup, 0.0), R * max(windup_end, 0.0)
    dv_before = dv_pump if drive_order else dv_turb
    scale = 0.0
    change = 0.0
    for j in range(J + 1):
        if j < J:
            x1_start = q[1 + j]
            x1_end = q[1 + j] + 0.5 * h * (2.0 * v[1 + j] + dv[1 + j] - dv_turb)
            dv_after = dv[1 + j]
        else:
            x1_start, x1_end = R * min(windup, 0.0), R * min(windup_end, 0.0)
            dv_after = dv_turb if drive_order else dv_pump
        force = chord_secant_force(comp_start[j], x1_start - x0_start, x1_end - x0_end, inv_2r, two_r, cb, sb, kc,
                                   j == 0 or j == J)
        compensation = tang[j] - tang_el[j] + 0.25 * h * kappa[j] * (dv_after - dv_before)
        total = force + compensation
        change = max(change, abs(total - t_elem[j]))
        scale = max(scale, abs(total))
        t_elem[j] = total
        t_bar[j] = force
        t_cmp[j] = compensation
        x0_start, x0_end = x1_start, x1_end
        dv_before = dv_after
    return change > CHORD_TOLERANCE * (1.0 + scale)


@njit(cache=True, error_model="numpy", fastmath=FAST)
def advance(q, v, z, step_offset, n_steps, h, p, inputs, bench, record_every, record_last,
            rec_t, rec_q, rec_v, rec_z, rec_normal, rec_friction, rec_torque, rec_ledger, rec_start,
            ledger, stats, torque_per_step, resistance_per_step):
    """Integrate ``n_steps`` fixed steps of size h from the time step_offset h with inputs held.

    Except: a non-empty ``torque_per_step`` / ``resistance_per_step`` gives the engine torque T_e /
    the extra road resistance of step s (index s, the last entry past its end): an input profile.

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
    consistent = discrete and p[P_CONSISTENT] != 0.0  # MODEL.md s6 instead of s1
    kc, cc = p[P_CHORD_STIFFNESS], p[P_CHORD_DAMPING]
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
    inv_2r = 0.5 / R
    two_r = 2.0 * R
    inv_vc = 1.0 / vc
    inv_r = 1.0 / R

    seg = np.zeros(J + 1)
    # consistent formulation, per segment 0..J (segment j joins chain nodes j and j+1; node 0 is
    # the end next to element 1, node J+1 the one next to element J): tangential force on the
    # node after it, outward push on each node, tangent stiffness, and its linear-system share
    tang = np.zeros(J + 1)
    tang_mid = np.zeros(J + 1)
    tang_el = np.zeros(J + 1)  # the elastic part of tang
    comp_start = np.zeros(J + 1)  # compression at the step's start, for the passes' secants
    # what a pass applies per segment (MODEL.md s6 passes below): t_elem on the elements; on the
    # flanges t_cmp by the matrix's order and t_bar split by lam (the pump's share of the end next
    # to element 1: 1 in drive, 0 in coast, between when the step crosses w = 0)
    t_elem = np.zeros(J + 1)
    t_bar = np.zeros(J + 1)
    t_cmp = np.zeros(J + 1)
    radial = np.zeros(J + 1)
    kappa = np.zeros(J + 1)
    c_tan = np.zeros(J + 1)
    k_seg = np.zeros(J + 1)
    dv_pos = np.zeros(n)
    lam_box = np.zeros(1)
    lam = 1.0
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
    f_applied = np.zeros(J)  # the friction force of the step as the solve applied it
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
    n_torque, n_resistance = torque_per_step.shape[0], resistance_per_step.shape[0]
    for s in range(n_steps + 1):
        t = (step_offset + s) * h  # from the global step index: the same instant however the run is cut
        if n_torque > 0:
            te = torque_per_step[min(s, n_torque - 1)]
        if n_resistance > 0:
            extra = resistance_per_step[min(s, n_resistance - 1)]
        te_step = te  # T_e of this step: the command, plus the firing harmonics at the crank angle
        if p[P_PULSE_COUNT] > 0.0 and not on_bench:
            te_step = te + engine_pulsation_torque(q[0], v[0], h, p)
        # ---------------- the state at the start of the step (MODEL.md s1-3) ---------------
        vt = v[it]
        windup = q[0] - q[it]
        windup_rate = v[0] - vt
        t_couple, k_couple, c_couple, e_couple = wind_up_coupling(windup, windup_rate, p)
        sum_f = 0.0
        p_heat = 0.0
        p_redir = 0.0
        ke_el = 0.0
        e_bristle = 0.0
        e_chain = 0.0
        p_coil = 0.0
        drive = windup >= 0.0
        if consistent:
            # the ends sit on whichever flange edge reaches further in (MODEL.md s6.1)
            x_before = R * windup if drive else 0.0
            xd_before = R * windup_rate if drive else 0.0
            for j in range(J + 1):
                if j < J:
                    x_after, xd_after = q[1 + j], v[1 + j]
                else:
                    x_after = 0.0 if drive else R * windup
                    xd_after = 0.0 if drive else R * windup_rate
                f_chord, c_half, s_half, kappa[j], c_tan[j], compression, elastic, rate = chord_segment(
                    x_before, x_after, xd_before, xd_after, inv_2r, two_r, cb, sb, kc, cc, j == 0 or j == J)
                seg[j] = f_chord
                tang[j] = f_chord * c_half
                tang_el[j] = elastic * c_half
                radial[j] = f_chord * s_half
                comp_start[j] = compression
                e_chain += elastic * elastic
                p_coil += (f_chord - elastic) * rate
                if j == 0 and compression < -LIFT_GAP_M and s < n_steps:
                    stats[S_LIFTED_FIRST_END] += h
                if j == J and compression < -LIFT_GAP_M and s < n_steps:
                    stats[S_LIFTED_LAST_END] += h
                x_before, xd_before = x_after, xd_after
        if discrete:
            x_before = R * windup  # the paper's x_0, pump end plate
            xd_before = R * windup_rate
            for i in range(J):
                u = v[1 + i]
                wabs = u + R * vt
                if consistent:
                    nf = normal_force(m, inv_r, R * vt, u, 1.0, radial[i], radial[i + 1])
                else:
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
                    nf = normal_force(m, inv_r, R * vt, u, sh_i, seg[i], seg_next)
                    p_redir += (1.0 - ch[i]) * (seg[i] - seg_next) * wabs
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
                ke_el += wabs * wabs
                e_bristle += na * z[i] * z[i]
        if not discrete:
            t_pump = t_couple
            t_turb = t_couple
        elif consistent:  # the flange torques: R times the tangential end forces at its edges (s6.2, s6.4)
            if drive:
                t_pump = ns * R * tang[0] + t_couple
                t_turb = ns * R * (tang[J] - sum_f) + t_couple
            else:
                t_pump = -ns * R * tang[J] + t_couple
                t_turb = -ns * R * (tang[0] + sum_f) + t_couple
        else:
            seg[J] = segment_force(x_before, 0.0, xd_before, 0.0, k, c_seg)
            e_chain += k * x_before * k * x_before
            p_coil += c_seg * xd_before * xd_before
            t_pump = ns * R * seg[0] + t_couple
            t_turb = ns * R * (seg[J] - sum_f) + t_couple
        t_ts, t_lds, t_rds, t_tl, t_tr, e_shaft, p_shaft = shaft_torques(
            q[it], q[ig], q[il], q[ir], q[ic], vt, v[ig], v[il], v[ir], v[ic], ratio, offset, p)
        t_road = road_resistance_torque(v[ic], extra, p)
        if t_pump > stats[S_PEAK_TORQUE]:
            stats[S_PEAK_TORQUE] = t_pump
            stats[S_PEAK_TIME] = t
        if t_pump < stats[S_MIN_TORQUE]:
            stats[S_MIN_TORQUE] = t_pump
            stats[S_MIN_TIME] = t

        # ---------------- ledger (trapezoid over the step just ended) ----------------------
        p_visc = c_couple * windup_rate * windup_rate + ns * p_coil + (0.0 if on_bench else p_shaft)
        if consistent:  # the chain's and friction's shares: booked per step below
            p_drive = t_couple * windup_rate
        else:
            p_drive = t_pump * v[0] - (t_turb + ns * R * sum_f) * vt  # friction's share: booked per step below
        if ledger[_LG_READY] != 0.0 and s > 0:
            ledger[L_VISCOUS_DISSIPATION] += a2 * (ledger[_LG_VISC] + p_visc)
            ledger[L_REDIRECTION_WORK] += a2 * (ledger[_LG_REDIR] + ns * p_redir)
            ledger[L_FRICTION_HEAT] += a2 * (ledger[_LG_HEAT] + ns * p_heat)
            if on_bench:
                ledger[L_INPUT_WORK] += a2 * (ledger[_LG_DRIVE] + p_drive)
        ledger[_LG_READY] = 1.0
        ledger[_LG_VISC] = p_visc
        ledger[_LG_REDIR] = ns * p_redir
        ledger[_LG_HEAT] = ns * p_heat
        ledger[_LG_DRIVE] = p_drive
        e_damper = (ns * e_chain / (2.0 * (kc if consistent else k)) if discrete else 0.0) + e_couple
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
                rec_torque[row, 2] = te_step
                rec_ledger[row, :] = ledger[:N_LEDGER]
                rows += 1
        if s == n_steps:
            break

        # ---------------- the linear system's fixed parts -----------------------------------
        # Spring forces extrapolated half a step, F+ = F + h/2 dF/dt: the trapezoid's
        # Q(q0) - h/2 K v0 for the chain (absolute element velocities w_i = x_i' + R w_t).
        if consistent:
            xd_before = R * windup_rate if drive else 0.0
            for j in range(J + 1):
                if j < J:
                    xd_after = v[1 + j]
                else:
                    xd_after = 0.0 if drive else R * windup_rate
                tang_mid[j] = tang[j] - a2 * kappa[j] * (xd_after - xd_before)
                k_seg[j] = ns * (a4 * kappa[j] + a2 * c_tan[j])
                t_elem[j] = tang_mid[j]  # the first pass: the linearised trapezoid
                t_bar[j] = tang_mid[j]
                t_cmp[j] = 0.0
                xd_before = xd_after
            lam = 1.0 if drive else 0.0
        elif discrete:
            w_before = R * v[0]
            for i in range(J):
                w_i = v[1 + i] + R * vt
                seg_mid[i] = seg[i] + a2 * k * (w_before - w_i)
                w_before = w_i
            seg_mid[J] = seg[J] + a2 * k * (w_before - R * vt)
        # pump row
        chain_pump = ns * k_eff * R * R if discrete else 0.0
        rhs_pump = te_step - t_couple - a2 * (k_couple * windup_rate)
        if discrete and not consistent:
            rhs_pump -= ns * R * seg_mid[0]
        # driveline rows: h (Q - h/2 K v) over (t, g, l, r, c)
        q_t = t_couple - t_ts + a2 * k_couple * windup_rate
        if discrete and not consistent:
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
            # tridiagonal order: pump, elements 1..J; in coast (consistent formulation) the pump
            # pushes element J: elements 1..J, pump
            pp = 0 if (drive or not consistent) else J
            off = 1 if pp == 0 else 0
            if consistent:
                k_pump = k_seg[0] if drive else k_seg[J]
                k_turb = k_seg[J] if drive else k_seg[0]
                di[pp] = p[P_I_PUMP] + a4 * k_couple + a2 * c_couple + k_pump * R * R
                lo[pp] = -k_pump * R if pp > 0 else 0.0
                up[pp] = -k_pump * R if pp == 0 else 0.0
            else:
                di[0] = p[P_I_PUMP] + a4 * k_couple + a2 * c_couple + chain_pump
                up[0] = -ns * k_eff * R if discrete else 0.0
            bcol[pp] = -a4 * k_couple - a2 * c_couple
            brow[pp] = bcol[pp]
            rhs[pp] = h * rhs_pump
            jf_tt = 0.0
            qf_t = 0.0
            for i in range(J):
                row = 1 + i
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
                if consistent:
                    pos = i + off
                    lo_c = -k_seg[i]
                    up_c = -k_seg[i + 1]
                    border = h * R * jf
                    if drive:
                        if i == 0:  # after the pump
                            lo_c *= R
                        if i == J - 1:  # before the turbine
                            border -= k_seg[J] * R
                            up_c = 0.0
                    else:
                        if i == 0:  # after the turbine
                            border -= k_seg[0] * R
                            lo_c = 0.0
                        if i == J - 1:  # before the pump
                            up_c *= R
                    di[pos] = ns * m + k_seg[i] + k_seg[i + 1] - h * jf
                    lo[pos] = lo_c
                    up[pos] = up_c
                    bcol[pos] = border
                    brow[pos] = border
                    rhs[pos] = h * ns * (t_elem[i] - t_elem[i + 1] + f0)
                else:
                    coef = ns * ch[i] * k_eff
                    di[row] = ns * m + 2.0 * coef - h * jf
                    lo[row] = -coef * (R if i == 0 else 1.0)
                    up[row] = -coef if i < J - 1 else 0.0
                    bcol[row] = h * R * jf - (coef * R if i == J - 1 else 0.0)
                    brow[row] = h * R * jf - (ns * R * k_eff if i == J - 1 else 0.0)
                    rhs[row] = h * ns * (ch[i] * (seg_mid[i] - seg_mid[i + 1]) + f0)
                jf_tt += R * R * jf
                qf_t -= R * ns * f0
            if consistent:
                delta = a4 * k_couple + a2 * c_couple + k_turb * R * R - h * jf_tt
            else:
                delta = a4 * k_couple + a2 * c_couple + chain_pump - h * jf_tt
            for a in range(5):
                rhs[it + a] = rhs_d[a]
            rhs[it] += h * qf_t
            if consistent:  # the chain's end forces on the flanges
                ends = -lam * t_bar[0] + (1.0 - lam) * t_bar[J]
                rhs[pp] += h * ns * R * (ends + (-t_cmp[0] if pp == 0 else t_cmp[J]))
                ends = -(1.0 - lam) * t_bar[0] + lam * t_bar[J]
                rhs[it] += h * ns * R * (ends + (t_cmp[J] if pp == 0 else -t_cmp[0]))
            if on_bench:
                di[pp] = 1.0
                up[pp] = 0.0
                lo[pp] = 0.0
                bcol[pp] = 0.0
                rhs[pp] = bench[B_SPEED] + bench_windup(bench, t + h)[1] - v[0]
                for a in range(5):
                    rhs[it + a] = 0.0
                rhs[it] = bench[B_SPEED] - vt
                delta = 0.0
                for i in range(nc):
                    brow[i] = 0.0
            if pp == 0:
                solve_bordered(lo, di, up, bcol, brow, dinv, delta, rhs, nc, dv, cp, ys, ws)
            else:  # back from (elements, pump) order
                solve_bordered(lo, di, up, bcol, brow, dinv, delta, rhs, nc, dv_pos, cp, ys, ws)
                dv[0] = dv_pos[J]
                for i in range(J):
                    dv[1 + i] = dv_pos[i]
                for a in range(5):
                    dv[nc + a] = dv_pos[nc + a]
            dvt = R * dv[it]  # turbine speed change as a guide velocity
            reversed_coil = False
            for i in range(J if frictional else 0):
                u1 = v[1 + i] + dv[1 + i] - dvt
                u_end[i] = u1  # the update uses these very bits: calls of any length agree
                gg[i], dgg[i], ee[i] = sliding_terms(u1, h, mu_s, mu_k, inv_vc, ks)
                if held[i]:  # force and bristle state from the same linear model
                    z_new[i] = held_decay[i] * z[i] + held_phi[i] * u1
                    f_applied[i] = -abs(nabs[i]) * (ks * z_new[i] + kd * (z_new[i] - z[i]) / h)
                    continue
                f_applied[i] = f_lin[i] + min(df_lin[i], df_cap) * (u1 - u_lin[i])  # what the solve used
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
            chord_again = False
            if consistent and iterations < CHORD_PASSES_MAX:
                chord_again = chord_pass(q, v, dv, windup, windup_rate, R, h, pp == 0, on_bench, bench, t, tang, tang_el,
                                         comp_start, kappa, t_elem, t_bar, t_cmp, lam_box, inv_2r, two_r, cb, sb, kc)
                lam = lam_box[0]
            if reversed_coil:
                stats[S_SECOND_PASSES] += 1
            if not (reversed_coil or chord_again):
                break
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
        if frictional:
            # friction work from the impulse the solve applied and the trapezoid's mean velocity:
            # the kinetic energy moves by exactly that, so the ledger closes however stiff the
            # bristle (a trapezoid over the state's force did not on the bench, where the guide
            # moves at R w_t and the reaction's work is large)
            work = 0.0
            impulse = 0.0
            for i in range(J):
                work -= f_applied[i] * (v[1 + i] + u_end[i])
                impulse += f_applied[i]
            ledger[L_FRICTION_WORK] += a2 * ns * work
            if on_bench:  # the turbine drive's work through the guide
                ledger[L_INPUT_WORK] += h * ns * R * impulse * vt
        if consistent and on_bench:
            # the drives' work on the chain: the step's end forces (as the passes applied them)
            # times the flanges' angle steps, so that the bench ledger closes like the free one
            node_first = R * dv[0] if pp == 0 else R * dv[it]
            node_last = R * dv[it] if pp == 0 else R * dv[0]
            damp_first = tang[0] - tang_el[0] - 0.5 * c_tan[0] * (dv[1] - node_first)
            damp_last = tang[J] - tang_el[J] - 0.5 * c_tan[J] * (node_last - dv[J])
            on_pump = -lam * t_bar[0] + (1.0 - lam) * t_bar[J] + (-damp_first if pp == 0 else damp_last)
            on_turb = -(1.0 - lam) * t_bar[0] + lam * t_bar[J] + (damp_last if pp == 0 else -damp_first)
            t1 = t + h
            turb_step = bench[B_TURBINE_OFFSET] + bench[B_SPEED] * t1 - q[it]
            pump_step = turb_step + bench_windup(bench, t1)[0] - (q[0] - q[it])
            ledger[L_INPUT_WORK] -= ns * R * (on_pump * pump_step + on_turb * turb_step)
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
            windup_end, rate_end = bench_windup(bench, t1)
            q[it] = bench[B_TURBINE_OFFSET] + bench[B_SPEED] * t1
            v[it] = bench[B_SPEED]
            q[0] = q[it] + windup_end
            v[0] = bench[B_SPEED] + rate_end
        else:
            ledger[L_INPUT_WORK] += te_step * (q[0] - q0_pump) + t_gear_extra * (q[ig] - q0_gear)
            ledger[L_INPUT_WORK] += t_wheel_extra * (q[il] - q0_left + q[ir] - q0_right)
            ledger[L_ROAD_WORK] += t_road * (q[ic] - q0_vehicle)
    return rows, status
