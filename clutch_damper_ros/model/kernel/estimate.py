"""The local error estimates of the step-size control (kernel/control.py): the weights that put
every state in torque-equivalent units, the step-doubling difference, the divided differences
of the last three points with the bristle states measured against the trapezoid's path, the
firing harmonics' share and the tolerance's torque scale.  Compiled like the rest of the kernel
(kernel/step.py: no allocation, no reference counting)."""

from __future__ import annotations

import math

from numba import njit

from ..layout import (
    LINK_DOWN, LINK_GEARED, LINK_K, LINK_UP, LINK_WIDTH,
    P_BRISTLE_STIFFNESS, P_CONV_STIFFNESS, P_DISCRETE, P_ELEMENT_MASS, P_I_PUMP, P_PULSE_AMPLITUDE, P_PULSE_COUNT,
    P_PULSE_ORDER, P_RADIUS, P_SEGMENT_STIFFNESS, P_SPRINGS, P_MU_K, P_MU_S, P_STRIBECK_VELOCITY, P_BRISTLE_ON_RAMP,
    N_BETA, N_CHORD_STIFFNESS, N_COILS, N_MASS, NESTED_WIDTH, P_NESTED, P_NESTED_COUNT, P_NESTED_ELEMENTS,
)
from ..friction import bristle_along_ramp, ramp_reach
from .driveline import block_layout
from .workspace import EL_N, EV_T_PUMP, EV_T_TURB, SV_LAST, SV_OLD, SV_OLDER, SV_START

FAST = {"contract", "arcp", "nsz"}  # no reassoc (runs must repeat bit for bit), no nnan/ninf (finite checks)
# integrator.bristle_estimate: second_difference (the estimate before the ramp, for old bags): the
# bristle term h^2/2 z'' x 4 (x 1 left the 6000 rpm, mu = 0.07 loop 0.62 % off at rtol 1e-3)
BRISTLE_SAFETY = 4.0


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def error_weights(p, ratio, J, weights):
    """N*m per unit of error of each state component: the torque an error of that size would
    change.  Element displacement: n_s R k (the segment force k dx at radius R, both springs);
    element velocity: n_s R sqrt(k m) (the same energy at the coil's frequency sqrt(k / m));
    a body's angle: the stiffness of the springs attached to it (a geared link's at the gearbox
    k / G^2); its speed: sqrt(that x its inertia).  The bristle state z_i is weighed with
    n_s R K_s |N_i| in ``error_estimate``.  A nested spring's coils (kernel/nested.py) by its own
    segment k_c cos^2(beta_c / 2) and coil mass, after the bodies' (``nested_weights``).
    ``weights``: 2 + 2 (1 + N) + 2 NESTED_MAX entries (workspace.py)."""
    R, ns, k, m = p[P_RADIUS], p[P_SPRINGS], p[P_SEGMENT_STIFFNESS], p[P_ELEMENT_MASS]
    discrete = p[P_DISCRETE] != 0.0 and J > 0
    k_damper = ns * R * R * k / (J + 1) if discrete else p[P_CONV_STIFFNESS]
    weights[0] = ns * R * k if discrete else 0.0
    weights[1] = ns * R * math.sqrt(k * m) if discrete else 0.0
    nb, nl, masses, _, links = block_layout(p)
    speeds = 3 + nb  # the speeds' weights: after the pump's and the block's angles
    # the angles' slots gather the stiffness; the speeds' slots first the geared links' (then / G^2)
    for b in range(1 + nb):
        weights[2 + b] = 0.0
        weights[speeds + b] = 0.0
    weights[2] = k_damper
    weights[3] = k_damper
    for link in range(nl):
        base = links + LINK_WIDTH * link
        up, down, k_link = int(p[base + LINK_UP]), int(p[base + LINK_DOWN]), p[base + LINK_K]
        if p[base + LINK_GEARED] != 0.0:
            weights[speeds + 1 + up] += k_link
        else:
            weights[3 + up] += k_link
        weights[3 + down] += k_link
    for b in range(nb):
        geared = weights[speeds + 1 + b]
        if geared != 0.0 and ratio != 0.0:
            weights[3 + b] += geared / (ratio * ratio)
    weights[speeds] = math.sqrt(weights[2] * p[P_I_PUMP])
    for b in range(nb):
        weights[speeds + 1 + b] = math.sqrt(weights[3 + b] * p[masses + b])
    base = speeds + 1 + nb
    for c in range(int(p[P_NESTED_COUNT])):
        entry = P_NESTED + NESTED_WIDTH * c
        k_c = p[entry + N_CHORD_STIFFNESS] * math.cos(0.5 * p[entry + N_BETA]) ** 2
        weights[base + 2 * c] = ns * R * k_c
        weights[base + 2 * c + 1] = ns * R * math.sqrt(k_c * p[entry + N_MASS])


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def nested_weights(p, J, nb, weights, i):
    """(displacement, velocity) weights of the state's element i (1-based) beyond the outer
    spring's: its nested chain's (``error_weights``)."""
    last = J - int(p[P_NESTED_ELEMENTS])
    c = 0
    while c < int(p[P_NESTED_COUNT]) - 1:
        last += int(p[P_NESTED + NESTED_WIDTH * c + N_COILS])
        if i <= last:
            break
        c += 1
    base = 2 + 2 * (1 + nb)
    return weights[base + 2 * c], weights[base + 2 * c + 1]


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def error_estimate(q, v, z, whole, weights, elem, bristle_weight, p):
    """max over the state of weight x |half-step solution - whole-step solution|, in N*m."""
    n = q.shape[0]
    J = z.shape[0]
    speeds = 2 + n - J  # 2 + (1 + N)
    Jo = J - int(p[P_NESTED_ELEMENTS])  # the outer spring's coils; a nested spring's weighed by its own
    worst = 0.0
    for b in range(n - J):
        i = 0 if b == 0 else J + b
        worst = max(worst, weights[2 + b] * abs(q[i] - whole[i]), weights[speeds + b] * abs(v[i] - whole[n + i]))
    for i in range(J):
        w_q, w_v = weights[0], weights[1]
        if i >= Jo:
            w_q, w_v = nested_weights(p, J, n - J - 1, weights, 1 + i)
        worst = max(worst, w_q * abs(q[1 + i] - whole[1 + i]), w_v * abs(v[1 + i] - whole[n + 1 + i]),
                    bristle_weight * abs(elem[EL_N, i]) * abs(z[i] - whole[2 * n + i]))
    return worst


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def difference_estimate(q, v, z, saved, h_older, h_old, h, weights, elem, bristle_weight, p):
    """max over the state of weight x the substep's local error, in N*m, from the velocities at
    the last three accepted points and after the step just taken (t0 < t1 < t2 < t3, steps
    h_older, h_old, h).  The trapezoid's local error is h^3/12 of the third derivative: for an
    angle or displacement that is v'' (twice the second divided difference of v over t1, t2,
    t3), for a speed v''' (six times the third divided difference over all four).  A bristle
    state z_i (friction.stepped_friction, first order) against the same state taken along the
    trapezoid's path from the substep's start (friction.bristle_along_ramp, second order),
    weighed with n_s R K_s |N_i| as in the doubling's estimate (``integrator.bristle_estimate:
    second_difference``, as before the ramp: h^2/2 z'' from z at t1, t2, t3, x BRISTLE_SAFETY).

    Returns (the estimate, the estimate at twice h): each term grown by its order, the
    trapezoid's (h^3) 8-fold, the bristles' (h^2, a first-order state) 4-fold
    (``integrator.coarsening: by_order``, kernel/control.py)."""
    n = q.shape[0]
    J = z.shape[0]
    speeds = 2 + n - J
    Jo = J - int(p[P_NESTED_ELEMENTS])
    older, old, last, start = saved[SV_OLDER], saved[SV_OLD], saved[SV_LAST], saved[SV_START]
    c_q = h * h * h / 6.0
    c_v = h * h * h / 2.0
    i01, i12, i23 = 1.0 / h_older, 1.0 / h_old, 1.0 / h  # no divisions in the loop: it runs every substep
    i012, i123, i0123 = 1.0 / (h_older + h_old), 1.0 / (h_old + h), 1.0 / (h_older + h_old + h)
    worst = 0.0
    for i in range(n):
        v0, v1, v2, v3 = older[n + i], old[n + i], last[n + i], v[i]
        d01 = (v1 - v0) * i01
        d12 = (v2 - v1) * i12
        d23 = (v3 - v2) * i23
        dd012 = (d12 - d01) * i012
        dd123 = (d23 - d12) * i123
        ddd = (dd123 - dd012) * i0123
        if 1 <= i <= Jo:
            w_q, w_v = weights[0], weights[1]
        elif 1 <= i <= J:  # a nested spring's coil
            w_q, w_v = nested_weights(p, J, n - J - 1, weights, i)
        else:
            b = 0 if i == 0 else i - J
            w_q, w_v = weights[2 + b], weights[speeds + b]
        worst = max(worst, w_q * c_q * abs(dd123), w_v * c_v * abs(ddd))
    trapezoid = worst
    if p[P_BRISTLE_ON_RAMP] == 0.0:
        c_z = BRISTLE_SAFETY * h * h
        for i in range(J):
            z1, z2, z3 = old[2 * n + i], last[2 * n + i], z[i]
            dd = ((z3 - z2) * i23 - (z2 - z1) * i12) * i123
            worst = max(worst, bristle_weight * abs(elem[EL_N, i]) * c_z * abs(dd))
    elif p[P_DISCRETE] != 0.0 and p[P_MU_S] > 0.0:
        mu_s, mu_k, ks = p[P_MU_S], p[P_MU_K], p[P_BRISTLE_STIFFNESS]
        inv_vc = 1.0 / p[P_STRIBECK_VELOCITY]
        g_max, inv_g_min = max(mu_s, mu_k) / ks, ks / min(mu_s, mu_k)
        for i in range(J):
            z0, u0, u1 = start[2 * n + i], start[n + 1 + i], v[1 + i]
            w = bristle_weight * abs(elem[EL_N, i])
            # where even the bound stays below the worst so far, max() would not change: the
            # ramp's exponentials are skipped (the paper run -3 % at J = 10 and 40, bit for bit);
            # 4 x that term stays below max(8 x trapezoid, 4 x worst) too
            if 1.001 * w * (abs(z[i] - z0) + ramp_reach(z0, u0, u1, h, g_max, inv_g_min)) <= worst:
                continue
            worst = max(worst, w * abs(z[i] - bristle_along_ramp(z0, u0, u1, h, mu_s, mu_k, inv_vc, ks)))
    return worst, max(8.0 * trapezoid, 4.0 * worst)


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def excitation_estimate(p, crank_speed, h):
    """N*m: how far a substep of size h flattens the engine's firing harmonics.  The step applies
    each harmonic's mean over the step (powertrain.engine_pulsation_torque), held: a boxcar
    mean, then a hold, whose response at the order's frequency w is A_k sinc^2(w h / 2), short of
    A_k by A_k (w h)^2 / 12.  The divided differences do not see it (the input is smooth in the
    state), step doubling did."""
    worst = 0.0
    for k in range(int(p[P_PULSE_COUNT])):
        wh = p[P_PULSE_ORDER + k] * crank_speed * h
        worst = max(worst, p[P_PULSE_AMPLITUDE + k] * wh * wh / 12.0)
    return worst


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def crosses_zero_windup(saved, rows, q, J):
    """Whether the wind-up changes sign between the saved points ``rows`` (in order) and the
    state q: the consistent chain's ends changed flange edges (KINK_LEVEL)."""
    now = q[0] - q[J + 1] >= 0.0
    for r in rows:
        if (saved[r, 0] - saved[r, J + 1] >= 0.0) != now:
            return True
    return False


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def torque_scale(ev, te, of_engine):
    """N*m the relative tolerance is of (``integrator.relative_to``): the damper torque now
    (``damper_torque``), or the larger of it and the engine torque now
    (``damper_or_engine_torque``): after a torque step from rest the damper's error is held to
    the torque it is about to carry, not to atol while it is still near 0."""
    now = max(abs(ev[EV_T_PUMP]), abs(ev[EV_T_TURB]))
    return max(now, abs(te)) if of_engine else now
