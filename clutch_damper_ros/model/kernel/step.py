"""One integrator step, in the order a reader checks it against doc/model.md.

* ``evaluate_state``: the forces at a state (s1 chain or s6 consistent chain, s2 friction, s3
  damper torques, s4 shafts and road) and the ledger's powers there;
* ``step_rates``: what depends on the step size at that state (the friction's decay over the
  step, the firing harmonics' mean over it);
* ``book_point``: the energy ledger at the state (trapezoid over the step that led there);
* ``solve_and_update``: the step itself.

Scheme (doc/integrator.md):

* Mechanics: the trapezoidal rule, linearised once per step (a W-method).  In generalised
  coordinates with absolute element positions y_i = x_i + R theta_t, so that the frame term
  m R alpha_t of doc/model.md s1 is exact and the mass matrix diagonal,

      [M + h^2/4 K + h/2 C - h J_f] dv = h [Q(q0, v0) - h/2 K v0 + f(v0)]

  with K, C the tangent stiffness and damping, Q the exact smooth forces at the start of the
  step and f the friction of the step (below).  Linear springs and dampers are integrated as
  by the trapezoidal rule: second order, free of numerical damping.
* Friction (doc/model.md s2): for a velocity held over the step, z' = v (1 - sign(v) z / g) is
  solved exactly (friction.stepped_friction) and the force taken at the step's end, implicit
  in the end velocity: L-stable for the stiff bristle (|N| K_s >> k) and for relaxation rates
  |v| / g ~ 1e5 1/s, exact in steady sliding.  It enters the solve as a line in the end
  velocity, first the tangent at the start velocity.  Where the exact step at the solved end
  velocity is further than ``friction_tolerance`` mu_s |N| from that line (a coil reversing
  across the stick/slip kink at v = 0, a breakaway) the next pass takes the line through the
  exact value there, with the tangent's slope but no flatter than the rate-held model's
  (the step is S-shaped in v and a flat tangent overshoots a reversal), up to
  ``friction_passes`` solves.  One law on both sides of the kink and a decision at a
  tolerance, not at the sign change: the step moves continuously with the inputs (1e-9 rad
  of stroke moves the torque by 1e-6 N*m).  The bristle state kept is the one the applied
  force implies.  N_i and cos(gamma_i/2) are taken at the start of the step.
* The linear system is tridiagonal over pump + elements, bordered by the turbine (spring to
  element J, friction reactions of all elements), coupled to the constant dense driveline
  block: one Thomas sweep with two right-hand sides and a Sherman-Morrison update.  The
  springs nested in the outer one (kernel/nested.py) are eliminated onto the pump's and the
  turbine's rows first.

Energy ledger: input and road work are exact for the held inputs (torque times angle step);
friction work is the impulse the solve applied times the step's mean sliding velocity; viscous
dissipation, friction heat and the paper's redirection power are integrated by the trapezoidal
rule from the state, so the ledger's closure is a genuine check of the integration, converging
as the step shrinks.

Formulations (``arc_spring.formulation``): the paper's chain of doc/model.md s1 (pump at element 1,
turbine at element J, both ends bilateral) or the consistent one of s6 (the ends on whichever
flange edges reach further in, unilateral end segments, forces from a chord potential with
the exact tangent stiffness).  In coast the pump pushes element J, so the tridiagonal order
becomes elements 1..J, pump.
"""

from __future__ import annotations

import math

from numba import njit

from ..arc_spring import half_angle_cos_sin, normal_force, segment_force
from ..friction import held_rate_step, midpoint_sliding_terms, sliding_terms, stepped_friction
from ..layout import (
    B_ON, B_SPEED, B_TURBINE_OFFSET,
    L_BRISTLE, L_FRICTION_HEAT, L_FRICTION_WORK, L_INPUT_WORK, L_KINETIC, L_POTENTIAL, L_REDIRECTION_WORK,
    L_ROAD_WORK, L_VISCOUS_DISSIPATION, LIFT_GAP_M,
    P_BETA, P_BRISTLE_DAMPING, P_BRISTLE_STIFFNESS, P_CHORD_DAMPING, P_CHORD_STIFFNESS, P_CONSISTENT, P_DISCRETE,
    N_PARAMS, P_BLOCK_SIZE, P_ELEMENT_MASS, P_FRICTION_PASSES, P_FRICTION_TOL, P_I_PUMP,
    P_MU_K, P_MU_S, P_PULSE_COUNT, P_RADIUS, P_SEGMENT_DAMPING, P_SEGMENT_STIFFNESS, P_SPRINGS,
    P_NESTED_COUNT, P_NESTED_ELEMENTS, P_STRIBECK_VELOCITY, P_FRICTION_MIDPOINT,
)
from ..powertrain import engine_pulsation_torque, road_resistance_torque, wind_up_coupling
from ..stages import ROLE_GEARBOX, ROLE_VEHICLE, ROLE_WHEEL
from .chain import CHORD_PASSES_MAX, bench_windup, chord_pass, coil_friction, store_segment
from .driveline import block_shape, link_torques, role_of
from .linear_solve import solve_bordered
from .nested import (nested_back_substitute, nested_bench_work, nested_chain, nested_eliminate, nested_forces,
                     nested_mid_forces)
from .workspace import (
    DR_K, EL_CH, EL_DF_LIN, EL_DG, EL_E, EL_F_APPLIED, EL_F_LIN, EL_FR, EL_G, EL_LOAD, EL_N, EL_N_RATE,
    EL_N_STEP, EL_U_END, EL_U_LIN, EL_Z_NEW,
    EV_BRISTLE, EV_C_COUPLE, EV_DRIVE, EV_K_COUPLE, EV_KINETIC, EV_LIFTED_FIRST, EV_LIFTED_LAST, EV_P_DRIVE,
    EV_P_HEAT, EV_P_REDIR, EV_P_VISC, EV_POTENTIAL, EV_SUM_F, EV_T_COUPLE, EV_T_PUMP,
    EV_T_ROAD, EV_T_TURB, EV_TE, EV_TE_STEP, EV_WINDUP, EV_WINDUP_RATE,
    LG_DRIVE, LG_H, LG_HEAT, LG_READY, LG_REDIR, LG_VISC,
    SG_C_TAN, SG_FORCE, SG_K_SEG, SG_KAPPA, SG_MID, SG_RADIAL, SG_RADIAL_RATE, SG_T_BAR, SG_T_CMP, SG_T_ELEM, SG_TANG,
    SG_TANG_EL, SG_TANG_MID, SY_BCOL, SY_BROW, SY_DI, SY_LO, SY_UP, VC_BLOCK_RHS, VC_DV, VC_DV_POS, VC_FORCE, VC_Q0,
    VC_RHS,
)

FAST = {"contract", "arcp", "nsz"}  # no reassoc (runs must repeat bit for bit), no nnan/ninf (finite checks)
# _nrt=False (numba's runtime off): these functions allocate nothing, and without the runtime an array
# passed from one to another costs no reference counting (with it: 21 % of a substep's time, perf)

STATUS_OK = 0
STATUS_DIVERGED = 1
STATUS_CLUTCH_SLIPS = 2  # the locked clutch cannot hold at a grid point: the caller lets it slip from there


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def chain_constants(p, J):
    """What both the state's forces and the step read of the parameters (doc/model.md s1, s2,
    s6): (R, n_s, k, c, m, mu_s, mu_k, K_s, K_d, discrete, consistent, frictional, k_chord,
    cos(beta/2), sin(beta/2), 1/(2R), 2R, 1/V_c)."""
    R = p[P_RADIUS]
    mu_s = p[P_MU_S]
    discrete = p[P_DISCRETE] != 0.0 and J > 0
    half_beta = 0.5 * p[P_BETA]
    return (R, p[P_SPRINGS], p[P_SEGMENT_STIFFNESS], p[P_SEGMENT_DAMPING], p[P_ELEMENT_MASS], mu_s, p[P_MU_K],
            p[P_BRISTLE_STIFFNESS], p[P_BRISTLE_DAMPING], discrete, discrete and p[P_CONSISTENT] != 0.0,
            discrete and mu_s > 0.0, p[P_CHORD_STIFFNESS], math.cos(half_beta), math.sin(half_beta), 0.5 / R,
            2.0 * R, 1.0 / p[P_STRIBECK_VELOCITY])


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def evaluate_state(q, v, z, te, extra, ratio, offset, plate_offset, p, bench, seg, elem, ev, vec, shape):
    """The forces at the state (q, v, z) with engine torque ``te`` held (doc/model.md s1-s4);
    ``plate_offset``: the friction control plate's (powertrain.plate_torque; the ledger's LG_PLATE).

    Fills ``seg`` and ``elem`` (per segment and element: chain forces, N_i, f_i, g(v_i)), ``ev``
    (the damper torques T_pump and T_turbine of s3, the road load, the ledger's powers and stored
    energies) and ``vec`` (the driveline block's link and body torques of s4,
    driveline.link_torques).  Independent of the step size.
    """
    J = z.shape[0]
    it = J + 1
    Jo = J - int(p[P_NESTED_ELEMENTS])  # the outer spring's; the nested ones' follow (kernel/nested.py)
    nested_on = p[P_NESTED_COUNT] > 0.0
    n_rates = p[P_FRICTION_MIDPOINT] != 0.0  # dN_i/dt only for the midpoint friction step
    nb = block_shape(shape)[0]
    (R, ns, k, c_seg, m, mu_s, mu_k, ks, kd, discrete, consistent, frictional, kc, cb, sb, inv_2r, two_r,
     inv_vc) = chain_constants(p, J)
    cc = p[P_CHORD_DAMPING]
    on_bench = bench[B_ON] != 0.0
    inv_4r = 0.25 / R
    inv_r = 1.0 / R

    vt = v[it]
    windup = q[0] - q[it]
    windup_rate = v[0] - vt
    t_couple, k_couple, c_couple, e_couple = wind_up_coupling(windup, windup_rate, p, plate_offset)
    sum_f = 0.0
    p_heat = 0.0
    p_redir = 0.0
    ke_el = 0.0
    e_bristle = 0.0
    e_chain = 0.0
    p_coil = 0.0
    drive = windup >= 0.0
    lifted_first = 0.0
    lifted_last = 0.0
    x_before = 0.0
    xd_before = 0.0
    if consistent:
        # the ends sit on whichever flange edge reaches further in (doc/model.md s6.1)
        x_before = R * windup if drive else 0.0
        xd_before = R * windup_rate if drive else 0.0
        for j in range(Jo + 1):
            if j < Jo:
                x_after, xd_after = q[1 + j], v[1 + j]
            else:
                x_after = 0.0 if drive else R * windup
                xd_after = 0.0 if drive else R * windup_rate
            elastic_2, damping_power, compression = store_segment(
                seg, j, x_before, x_after, xd_before, xd_after, inv_2r, two_r, cb, sb, kc, cc, j == 0 or j == Jo,
                n_rates)
            e_chain += elastic_2
            p_coil += damping_power
            if j == 0 and compression < -LIFT_GAP_M:
                lifted_first = 1.0
            if j == Jo and compression < -LIFT_GAP_M:
                lifted_last = 1.0
            x_before, xd_before = x_after, xd_after
    n_first = n_last = n_sum_f = n_heat = n_ke = n_energy = n_coil = n_bristle = 0.0
    if nested_on:  # before the outer coils: their N carries the nested coils' load
        n_first, n_last, n_sum_f, n_heat, n_ke, n_energy, n_coil, n_bristle = nested_forces(
            q, v, z, p, seg, elem, Jo, windup, windup_rate, vt, R, frictional, mu_s, mu_k, inv_vc, ks, kd)
    if discrete:
        x_before = R * windup  # the paper's x_0, pump end plate
        xd_before = R * windup_rate
        for i in range(Jo):
            u = v[1 + i]
            wabs = u + R * vt
            if consistent:
                nf = normal_force(m, inv_r, R * vt, u, 1.0, seg[SG_RADIAL, i], seg[SG_RADIAL, i + 1])
                if n_rates:
                    elem[EL_N_RATE, i] = seg[SG_RADIAL_RATE, i] + seg[SG_RADIAL_RATE, i + 1]
                if nested_on:
                    nf += elem[EL_LOAD, i]
            else:
                x_i = q[1 + i]
                x_after = q[2 + i] if i < Jo - 1 else 0.0
                xd_i = v[1 + i]
                xd_after = v[2 + i] if i < Jo - 1 else 0.0
                elastic = k * (x_before - x_i)
                e_chain += elastic * elastic
                f_in = segment_force(x_before, x_i, xd_before, xd_i, k, c_seg)
                seg[SG_FORCE, i] = f_in
                p_coil += c_seg * (xd_before - xd_i) * (xd_before - xd_i)
                ch_i, sh_i = half_angle_cos_sin(x_before, x_after, inv_4r, cb, sb)
                elem[EL_CH, i] = ch_i
                seg_next = segment_force(x_i, x_after, xd_i, xd_after, k, c_seg)
                if n_rates:  # dN/dt: sin(gamma/2) k (F_i + F_i+1)' + cos(gamma/2) (gamma/2)' (F_i + F_i+1)
                    elem[EL_N_RATE, i] = (xd_before - xd_after) * (sh_i * k - ch_i * inv_4r * (f_in + seg_next))
                x_before = x_i
                xd_before = xd_i
                nf = normal_force(m, inv_r, R * vt, u, sh_i, f_in, seg_next)
                p_redir += (1.0 - ch_i) * (f_in - seg_next) * wabs
            elem[EL_N, i] = nf
            na = abs(nf)
            if frictional:
                f, heat = coil_friction(elem, i, na, z[i], u, mu_s, mu_k, inv_vc, ks, kd)
                p_heat += heat
            else:
                f = 0.0
            elem[EL_FR, i] = f
            sum_f += f
            ke_el += wabs * wabs
            e_bristle += na * z[i] * z[i]
    if not discrete:
        t_pump = t_couple
        t_turb = t_couple
    elif consistent:  # the flange torques: R times the tangential end forces at its edges (s6.2, s6.4)
        first_end, last_end = seg[SG_TANG, 0], seg[SG_TANG, Jo]
        if nested_on:  # the nested springs' ends on the same edges, their coils' friction on the guide
            first_end += n_first
            last_end += n_last
            sum_f += n_sum_f
            p_heat += n_heat
            p_coil += n_coil
            e_bristle += n_bristle
        if drive:
            t_pump = ns * R * first_end + t_couple
            t_turb = ns * R * (last_end - sum_f) + t_couple
        else:
            t_pump = -ns * R * last_end + t_couple
            t_turb = -ns * R * (first_end + sum_f) + t_couple
    else:
        seg[SG_FORCE, Jo] = segment_force(x_before, 0.0, xd_before, 0.0, k, c_seg)
        e_chain += k * x_before * k * x_before
        p_coil += c_seg * xd_before * xd_before
        t_pump = ns * R * seg[SG_FORCE, 0] + t_couple
        t_turb = ns * R * (seg[SG_FORCE, Jo] - sum_f) + t_couple
    e_shaft, p_shaft = link_torques(q, v, it, ratio, offset, p, vec, shape)
    vehicle = nb - 1  # the vehicle ends the stage list (stages.build_driveline)

    ev[EV_TE] = te
    ev[EV_T_PUMP] = t_pump
    ev[EV_T_TURB] = t_turb
    ev[EV_T_COUPLE], ev[EV_K_COUPLE], ev[EV_C_COUPLE] = t_couple, k_couple, c_couple
    ev[EV_WINDUP], ev[EV_WINDUP_RATE] = windup, windup_rate
    ev[EV_DRIVE] = 1.0 if drive else 0.0
    on_road = role_of(p, vehicle, nb) == ROLE_VEHICLE
    ev[EV_T_ROAD] = road_resistance_torque(v[it + vehicle], extra, p) if on_road else extra
    ev[EV_SUM_F] = sum_f
    ev[EV_LIFTED_FIRST], ev[EV_LIFTED_LAST] = lifted_first, lifted_last
    # the ledger's powers (trapezoid, book_point) and stored energies at this state
    ev[EV_P_VISC] = c_couple * windup_rate * windup_rate + ns * p_coil + (0.0 if on_bench else p_shaft)
    ev[EV_P_REDIR] = ns * p_redir
    ev[EV_P_HEAT] = ns * p_heat
    if consistent:  # the chain's and friction's shares: booked per step
        ev[EV_P_DRIVE] = t_couple * windup_rate
    else:
        ev[EV_P_DRIVE] = t_pump * v[0] - (t_turb + ns * R * sum_f) * vt  # friction's share: booked per step
    e_damper = (ns * e_chain / (2.0 * (kc if consistent else k)) if discrete else 0.0) + e_couple
    if nested_on:
        e_damper += ns * n_energy
    if on_bench:  # the drives supply the inertias' energy: keep only the damper's own
        ev[EV_KINETIC] = 0.5 * ns * m * ke_el + (0.5 * ns * n_ke if nested_on else 0.0)
        ev[EV_POTENTIAL] = e_damper
    else:
        kinetic = p[P_I_PUMP] * v[0] * v[0] + ns * m * ke_el
        if nested_on:
            kinetic += ns * n_ke
        for a in range(nb):
            kinetic += p[N_PARAMS + a] * v[it + a] * v[it + a]
        ev[EV_KINETIC] = 0.5 * kinetic
        ev[EV_POTENTIAL] = e_damper + e_shaft
    ev[EV_BRISTLE] = 0.5 * ns * ks * e_bristle


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def step_rates(q, v, h, p, bench, elem, ev):
    """What a step of size h needs beyond the state's forces: E_i = exp(-|v_i| h / g_i) for the
    exact bristle step (friction.sliding_terms) and T_e with the firing harmonics' mean over
    the step's crank travel (powertrain.engine_pulsation_torque)."""
    J = q.shape[0] - 1 - int(p[P_BLOCK_SIZE])
    if p[P_DISCRETE] != 0.0 and p[P_MU_S] > 0.0:
        midpoint = p[P_FRICTION_MIDPOINT] != 0.0
        for i in range(J):
            a = abs(v[1 + i]) * h / elem[EL_G, i]
            elem[EL_E, i] = math.exp(-a) if a < 40.0 else 0.0
            elem[EL_N_STEP, i] = elem[EL_N, i] + 0.5 * h * elem[EL_N_RATE, i] if midpoint else elem[EL_N, i]
    te_step = ev[EV_TE]
    if p[P_PULSE_COUNT] > 0.0 and bench[B_ON] == 0.0:
        te_step = te_step + engine_pulsation_torque(q[0], v[0], h, p)
    ev[EV_TE_STEP] = te_step


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def book_point(ledger, ev, h_before, trapezoid, on_bench):
    """The ledger at the evaluated state: the trapezoid over the step of size ``h_before`` that
    led here (unless ``trapezoid`` is False: the state was booked before), then this state's
    powers remembered and its stored energies set."""
    ledger[LG_H] = h_before
    if ledger[LG_READY] != 0.0 and trapezoid:
        a2 = 0.5 * h_before
        ledger[L_VISCOUS_DISSIPATION] += a2 * (ledger[LG_VISC] + ev[EV_P_VISC])
        ledger[L_REDIRECTION_WORK] += a2 * (ledger[LG_REDIR] + ev[EV_P_REDIR])
        ledger[L_FRICTION_HEAT] += a2 * (ledger[LG_HEAT] + ev[EV_P_HEAT])
        if on_bench:  # the drives' power
            ledger[L_INPUT_WORK] += a2 * (ledger[LG_DRIVE] + ev[EV_P_DRIVE])
    ledger[LG_READY] = 1.0
    ledger[LG_VISC] = ev[EV_P_VISC]
    ledger[LG_REDIR] = ev[EV_P_REDIR]
    ledger[LG_HEAT] = ev[EV_P_HEAT]
    ledger[LG_DRIVE] = ev[EV_P_DRIVE]
    ledger[L_KINETIC] = ev[EV_KINETIC]
    ledger[L_POTENTIAL] = ev[EV_POTENTIAL]
    ledger[L_BRISTLE] = ev[EV_BRISTLE]


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def solve_and_update(q, v, z, ledger, t, h, dinv, t_gear_extra, t_wheel_extra, ratio, p, bench, seg, elem, system,
                     vec, drive, ev, shape):
    """One step of size h from the evaluated state (q, v, z) at time t, in place: assemble the
    W-method's system, solve it (a second pass where a coil reverses, the consistent chain's
    discrete-gradient passes), update the state and book the step's work in ``ledger``.

    ``evaluate_state`` and ``step_rates`` (for this h) must have been called at this state.
    Returns (status, solves, passes the friction asked for).
    """
    J = z.shape[0]
    n = q.shape[0]
    Jo = J - int(p[P_NESTED_ELEMENTS])  # the outer spring's elements; the nested ones' follow (kernel/nested.py)
    nested_on = p[P_NESTED_COUNT] > 0.0
    nc = Jo + 1  # the bordered system's tridiagonal part: pump and outer coils; the block after it
    it = J + 1
    nb = block_shape(shape)[0]
    (R, ns, k, c_seg, m, mu_s, mu_k, ks, kd, discrete, consistent, frictional, kc, cb, sb, inv_2r, two_r,
     inv_vc) = chain_constants(p, J)
    passes_max = int(p[P_FRICTION_PASSES])
    passes_tol = p[P_FRICTION_TOL]
    on_bench = bench[B_ON] != 0.0
    a4 = 0.25 * h * h
    a2 = 0.5 * h
    k_eff = a4 * k + a2 * c_seg  # a segment's share of h^2/4 K + h/2 C
    df_cap = 0.5 * m / h  # cap on df/dv: Stribeck's negative slope must never empty a diagonal
    kd_mat = drive[DR_K]
    rhs = vec[VC_RHS]
    dv = vec[VC_DV]

    vt = v[it]
    windup, windup_rate = ev[EV_WINDUP], ev[EV_WINDUP_RATE]
    drive_dir = ev[EV_DRIVE] != 0.0
    t_couple, k_couple, c_couple = ev[EV_T_COUPLE], ev[EV_K_COUPLE], ev[EV_C_COUPLE]
    t_road = ev[EV_T_ROAD]
    te_step = ev[EV_TE_STEP]
    lam = 1.0

    # ---------------- the linear system's fixed parts -----------------------------------
    # Spring forces extrapolated half a step, F+ = F + h/2 dF/dt: the trapezoid's
    # Q(q0) - h/2 K v0 for the chain (absolute element velocities w_i = x_i' + R w_t).
    if consistent:
        xd_before = R * windup_rate if drive_dir else 0.0
        for j in range(Jo + 1):
            if j < Jo:
                xd_after = v[1 + j]
            else:
                xd_after = 0.0 if drive_dir else R * windup_rate
            tang_mid = seg[SG_TANG, j] - a2 * seg[SG_KAPPA, j] * (xd_after - xd_before)
            seg[SG_TANG_MID, j] = tang_mid
            seg[SG_K_SEG, j] = ns * (a4 * seg[SG_KAPPA, j] + a2 * seg[SG_C_TAN, j])
            seg[SG_T_ELEM, j] = tang_mid  # the first pass: the linearised trapezoid
            seg[SG_T_BAR, j] = tang_mid
            seg[SG_T_CMP, j] = 0.0
            xd_before = xd_after
        if nested_on:
            nested_mid_forces(v, p, seg, Jo, windup_rate, drive_dir, R, ns, h)
        lam = 1.0 if drive_dir else 0.0
    elif discrete:
        w_before = R * v[0]
        for i in range(Jo):
            w_i = v[1 + i] + R * vt
            seg[SG_MID, i] = seg[SG_FORCE, i] + a2 * k * (w_before - w_i)
            w_before = w_i
        seg[SG_MID, Jo] = seg[SG_FORCE, Jo] + a2 * k * (w_before - R * vt)
    # pump row
    chain_pump = ns * k_eff * R * R if discrete else 0.0
    rhs_pump = te_step - t_couple - a2 * (k_couple * windup_rate)
    if discrete and not consistent:
        rhs_pump -= ns * R * seg[SG_MID, 0]
    # driveline rows: h (Q - h/2 K v) over the block's bodies (the turbine first); the bodies'
    # torques from the links (driveline.link_torques), the inputs by role
    force = vec[VC_FORCE]
    block_rhs = vec[VC_BLOCK_RHS]
    for a in range(nb):
        acc = 0.0
        for b in range(nb):
            acc += kd_mat[a, b] * v[it + b]
        torque = force[a]
        if a == 0:
            torque = t_couple + torque + a2 * k_couple * windup_rate
            if discrete and not consistent:
                torque += ns * R * seg[SG_MID, Jo]
        role = role_of(p, a, nb)
        if role == ROLE_GEARBOX:
            torque = torque + t_gear_extra
        elif role == ROLE_WHEEL:
            torque = torque + t_wheel_extra
        elif role == ROLE_VEHICLE:
            torque = torque - t_road
        block_rhs[a] = h * (torque - a2 * acc)

    # ---------------- assemble and solve; a second pass where a coil reverses ------------
    midpoint = p[P_FRICTION_MIDPOINT] != 0.0  # N_i and g at the step's middle (friction.midpoint_sliding_terms)
    dg_share = 0.5 if midpoint else 1.0  # of dg/d|v| in the end velocity
    if frictional:
        for i in range(J):
            elem[EL_U_LIN, i] = v[1 + i]
            elem[EL_F_LIN, i], elem[EL_DF_LIN, i], _ = stepped_friction(
                abs(elem[EL_N_STEP, i]), z[i], v[1 + i], h, elem[EL_G, i], dg_share * elem[EL_DG, i], elem[EL_E, i],
                ks, kd)
            elem[EL_DF_LIN, i] = min(elem[EL_DF_LIN, i], df_cap)
    iterations = 0
    second_passes = 0
    pp = 0
    while True:
        iterations += 1
        # A = M + h^2/4 K + h/2 C - h J_f with the friction as f(v1) = f0 + slope (v1 - v0)
        # tridiagonal order: pump, elements 1..J; in coast (consistent formulation) the pump
        # pushes element J: elements 1..J, pump
        pp = 0 if (drive_dir or not consistent) else Jo
        off = 1 if pp == 0 else 0
        k_turb = 0.0
        if consistent:
            k_pump = seg[SG_K_SEG, 0] if drive_dir else seg[SG_K_SEG, Jo]
            k_turb = seg[SG_K_SEG, Jo] if drive_dir else seg[SG_K_SEG, 0]
            system[SY_DI, pp] = p[P_I_PUMP] + a4 * k_couple + a2 * c_couple + k_pump * R * R
            system[SY_LO, pp] = -k_pump * R if pp > 0 else 0.0
            system[SY_UP, pp] = -k_pump * R if pp == 0 else 0.0
        else:
            system[SY_DI, 0] = p[P_I_PUMP] + a4 * k_couple + a2 * c_couple + chain_pump
            system[SY_UP, 0] = -ns * k_eff * R if discrete else 0.0
        system[SY_BCOL, pp] = -a4 * k_couple - a2 * c_couple
        system[SY_BROW, pp] = system[SY_BCOL, pp]
        rhs[pp] = h * rhs_pump
        jf_tt = 0.0
        qf_t = 0.0
        for i in range(Jo):
            row = 1 + i
            jf = 0.0
            f0 = 0.0
            if frictional:  # the pass's line f(v1) = f_lin + slope (v1 - u_lin)
                slope = elem[EL_DF_LIN, i]
                f0 = elem[EL_F_LIN, i] + slope * (v[row] - elem[EL_U_LIN, i])
                jf = ns * slope
            if consistent:
                pos = i + off
                k_here, k_next = seg[SG_K_SEG, i], seg[SG_K_SEG, i + 1]
                lo_c = -k_here
                up_c = -k_next
                border = h * R * jf
                if drive_dir:
                    if i == 0:  # after the pump
                        lo_c *= R
                    if i == Jo - 1:  # before the turbine
                        border -= seg[SG_K_SEG, Jo] * R
                        up_c = 0.0
                else:
                    if i == 0:  # after the turbine
                        border -= seg[SG_K_SEG, 0] * R
                        lo_c = 0.0
                    if i == Jo - 1:  # before the pump
                        up_c *= R
                system[SY_DI, pos] = ns * m + k_here + k_next - h * jf
                system[SY_LO, pos] = lo_c
                system[SY_UP, pos] = up_c
                system[SY_BCOL, pos] = border
                system[SY_BROW, pos] = border
                rhs[pos] = h * ns * (seg[SG_T_ELEM, i] - seg[SG_T_ELEM, i + 1] + f0)
            else:
                coef = ns * elem[EL_CH, i] * k_eff
                system[SY_DI, row] = ns * m + 2.0 * coef - h * jf
                system[SY_LO, row] = -coef * (R if i == 0 else 1.0)
                system[SY_UP, row] = -coef if i < Jo - 1 else 0.0
                system[SY_BCOL, row] = h * R * jf - (coef * R if i == Jo - 1 else 0.0)
                system[SY_BROW, row] = h * R * jf - (ns * R * k_eff if i == Jo - 1 else 0.0)
                rhs[row] = h * ns * (elem[EL_CH, i] * (seg[SG_MID, i] - seg[SG_MID, i + 1]) + f0)
            jf_tt += R * R * jf
            qf_t -= R * ns * f0
        if consistent:
            delta = a4 * k_couple + a2 * c_couple + k_turb * R * R - h * jf_tt
        else:
            delta = a4 * k_couple + a2 * c_couple + chain_pump - h * jf_tt
        for a in range(nb):
            rhs[nc + a] = block_rhs[a]
        rhs[nc] += h * qf_t
        if consistent:  # the chain's end forces on the flanges
            t_bar_0, t_bar_j = seg[SG_T_BAR, 0], seg[SG_T_BAR, Jo]
            ends = -lam * t_bar_0 + (1.0 - lam) * t_bar_j
            rhs[pp] += h * ns * R * (ends + (-seg[SG_T_CMP, 0] if pp == 0 else seg[SG_T_CMP, Jo]))
            ends = -(1.0 - lam) * t_bar_0 + lam * t_bar_j
            rhs[nc] += h * ns * R * (ends + (seg[SG_T_CMP, Jo] if pp == 0 else -seg[SG_T_CMP, 0]))
        if nested_on:  # eliminated onto the pump's and the turbine's rows
            delta = nested_eliminate(v, p, seg, elem, system, rhs, Jo, pp, nc, drive_dir, lam, frictional, R, ns, h,
                                     delta)
        if on_bench:
            system[SY_DI, pp] = 1.0
            system[SY_UP, pp] = 0.0
            system[SY_LO, pp] = 0.0
            system[SY_BCOL, pp] = 0.0
            rhs[pp] = bench[B_SPEED] + bench_windup(bench, t + h)[1] - v[0]
            for a in range(nb):
                rhs[nc + a] = 0.0
            rhs[nc] = bench[B_SPEED] - vt
            delta = 0.0
            for i in range(nc):
                system[SY_BROW, i] = 0.0
        if pp == 0 and not nested_on:
            solve_bordered(system, dinv, delta, rhs, nc, shape, dv)
        else:  # back from (elements, pump) order, the block after the nested coils
            dv_pos = vec[VC_DV_POS]
            solve_bordered(system, dinv, delta, rhs, nc, shape, dv_pos)
            if pp == 0:
                for i in range(nc):
                    dv[i] = dv_pos[i]
            else:
                dv[0] = dv_pos[Jo]
                for i in range(Jo):
                    dv[1 + i] = dv_pos[i]
            for a in range(nb):
                dv[it + a] = dv_pos[nc + a]
            if nested_on:
                nested_back_substitute(dv, p, system, Jo, it)
        dvt = R * dv[it]  # turbine speed change as a guide velocity
        again = False  # the friction asks for another pass
        for i in range(J if frictional else 0):
            u1 = v[1 + i] + dv[1 + i] - dvt
            elem[EL_U_END, i] = u1  # the update uses these very bits: calls of any length agree
            if midpoint:
                g1, dg1, e1 = midpoint_sliding_terms(v[1 + i], u1, h, mu_s, mu_k, inv_vc, ks)
            else:
                g1, dg1, e1 = sliding_terms(u1, h, mu_s, mu_k, inv_vc, ks)
            na = abs(elem[EL_N_STEP, i])
            gain = na * (ks + kd / h)
            u_lin, f_lin, df_lin = elem[EL_U_LIN, i], elem[EL_F_LIN, i], elem[EL_DF_LIN, i]
            f_used = f_lin + df_lin * (u1 - u_lin)  # what the solve applied
            elem[EL_F_APPLIED, i] = f_used
            f1, df1, z1 = stepped_friction(na, z[i], u1, h, g1, dg1, e1, ks, kd)
            # the bristle state the applied force says, f = -|N| (K_s z1 + K_d (z1 - z0) / h):
            # force and state from one model, so a pass that stops short of the exact step
            # (a reversal at a long step) still dissipates what it applies
            elem[EL_Z_NEW, i] = (na * kd * z[i] / h - f_used) / gain if gain > 0.0 else z1
            if iterations < passes_max and abs(f1 - f_used) > passes_tol * (mu_s * na + 1e-12):
                # next pass: the line through the exact step's friction at u1, no flatter than
                # the rate-held model there (friction.held_rate_step): the step is S-shaped in
                # v, and a tangent on its flat part overshoots a reversal
                held_phi = held_rate_step(abs(u1) / g1, h)[1]
                elem[EL_U_LIN, i] = u1
                elem[EL_F_LIN, i] = f1
                elem[EL_DF_LIN, i] = min(df1, -gain * held_phi)
                again = True
        chord_again = False
        if consistent and iterations < CHORD_PASSES_MAX:
            chord_again, lam = chord_pass(q, v, dv, windup, windup_rate, R, h, pp == 0, on_bench, bench, t, seg,
                                          inv_2r, two_r, cb, sb, kc, Jo, 0, 0, 0.0, it)
            for c in range(int(p[P_NESTED_COUNT])):
                Jc, phi, _, kc_c, _, cb_c, sb_c, e0, s0 = nested_chain(p, c, Jo)
                again_c, _ = chord_pass(q, v, dv, windup, windup_rate, R, h, pp == 0, on_bench, bench, t, seg,
                                        inv_2r, two_r, cb_c, sb_c, kc_c, Jc, e0, s0, 0.5 * R * phi, it)
                chord_again = chord_again or again_c
        if again:
            second_passes += 1
        if not (again or chord_again):
            break

    # ---------------- update (trapezoidal positions) -----------------------------------
    total = 0.0
    for i in range(n):
        total += dv[i]
    if not math.isfinite(total):
        return STATUS_DIVERGED, iterations, second_passes
    if frictional:
        # friction work from the impulse the solve applied and the trapezoid's mean velocity:
        # the kinetic energy moves by exactly that, so the ledger closes however stiff the
        # bristle (a trapezoid over the state's force did not on the bench, where the guide
        # moves at R w_t and the reaction's work is large)
        work = 0.0
        impulse = 0.0
        for i in range(J):
            work -= elem[EL_F_APPLIED, i] * (v[1 + i] + elem[EL_U_END, i])
            impulse += elem[EL_F_APPLIED, i]
        ledger[L_FRICTION_WORK] += a2 * ns * work
        if on_bench:  # the turbine drive's work through the guide
            ledger[L_INPUT_WORK] += h * ns * R * impulse * vt
    if consistent and on_bench:
        # the drives' work on the chain: the step's end forces (as the passes applied them)
        # times the flanges' angle steps, so that the bench ledger closes like the free one
        node_first = R * dv[0] if pp == 0 else R * dv[it]
        node_last = R * dv[it] if pp == 0 else R * dv[0]
        damp_first = seg[SG_TANG, 0] - seg[SG_TANG_EL, 0] - 0.5 * seg[SG_C_TAN, 0] * (dv[1] - node_first)
        damp_last = seg[SG_TANG, Jo] - seg[SG_TANG_EL, Jo] - 0.5 * seg[SG_C_TAN, Jo] * (node_last - dv[Jo])
        t_bar_0, t_bar_j = seg[SG_T_BAR, 0], seg[SG_T_BAR, Jo]
        on_pump = -lam * t_bar_0 + (1.0 - lam) * t_bar_j + (-damp_first if pp == 0 else damp_last)
        on_turb = -(1.0 - lam) * t_bar_0 + lam * t_bar_j + (damp_last if pp == 0 else -damp_first)
        t1 = t + h
        turb_step = bench[B_TURBINE_OFFSET] + bench[B_SPEED] * t1 - q[it]
        pump_step = turb_step + bench_windup(bench, t1)[0] - (q[0] - q[it])
        ledger[L_INPUT_WORK] -= ns * R * (on_pump * pump_step + on_turb * turb_step)
        if nested_on:
            ledger[L_INPUT_WORK] -= ns * R * nested_bench_work(dv, p, seg, Jo, it, pp == 0, lam, pump_step, turb_step, R)
    q0_pump = q[0]
    v_pump = v[0] + dv[0]
    q[0] += a2 * (v[0] + v_pump)
    v[0] = v_pump
    for i in range(J):
        u_new = elem[EL_U_END, i] if frictional else v[1 + i] + dv[1 + i] - R * dv[it]
        q[1 + i] += a2 * (v[1 + i] + u_new)
        v[1 + i] = u_new
        z[i] = elem[EL_Z_NEW, i] if frictional else 0.0
    q0 = vec[VC_Q0]  # the block's angles at the step's start, for the ledger below
    for a in range(nb):
        q0[a] = q[it + a]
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
        ledger[L_INPUT_WORK] += te_step * (q[0] - q0_pump)
        for a in range(nb):
            role = role_of(p, a, nb)
            if role == ROLE_GEARBOX:
                ledger[L_INPUT_WORK] += t_gear_extra * (q[it + a] - q0[a])
            elif role == ROLE_WHEEL:
                ledger[L_INPUT_WORK] += t_wheel_extra * (q[it + a] - q0[a])
            elif role == ROLE_VEHICLE:
                ledger[L_ROAD_WORK] += t_road * (q[it + a] - q0[a])
    return STATUS_OK, iterations, second_passes
