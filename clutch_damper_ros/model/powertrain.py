"""Around the damper (paper s4.1, Eqs. 6-7; doc/model.md s4, signs fixed): the damper's
pump-turbine stages that act on the wind-up angle directly (conventional damper, inner damper,
end stop), the road load and the engine's firing harmonics.  The driveline's bodies and shafts
are the stage list's (model/stages.py, kernel/driveline.py); the default's equations

    I_p th_p'' = T_e - T_pump             I_l th_l'' = T_lds - T_tl
    I_t th_t'' = T_turbine - T_ts         I_r th_r'' = T_rds - T_tr
    I_g th_g'' = T_ts - (T_lds+T_rds)/G   I_c th_c'' = T_tl + T_tr - T_r

    T_ts  = k_ts (th_t - th_g) + c_ts (w_t - w_g)
    T_lds = k_ds (th_g / G + phi - th_l) + c_ds (w_g / G - w_l)
    T_tl  = k_tyre (th_l - th_c) + c_tyre (w_l - w_c)

phi is the differential's angle offset fixed at the last engagement, so that a change of G
never steps the drive-shaft wind-up.  In neutral (G = 0) the differential is free and the drive
shafts carry no torque.
"""

from __future__ import annotations

import math

from numba import njit

FAST = {"contract", "arcp", "nsz"}  # no reassoc (runs must repeat bit for bit), no nnan/ninf (finite checks)

from .layout import (
    P_CONV_DAMPING, P_CONV_STIFFNESS, P_DISCRETE,
    P_DRAG_TORQUE_COEF, P_GRADE_TORQUE, P_INNER_ANGLE, P_INNER_DAMPING, P_INNER_ON,
    P_INNER_STIFFNESS, P_PLATE_CLEARANCE, P_PLATE_ON, P_PLATE_STIFFNESS, P_PLATE_TORQUE, P_ROLLING_TORQUE,
    P_PULSE_AMPLITUDE, P_PULSE_COUNT, P_PULSE_ORDER, P_PULSE_PHASE,
    P_STOP_ANGLE, P_STOP_ON, P_STOP_STIFFNESS, P_TYRE_RADIUS,
)

# rolling resistance fades in below this speed so that it never drives the car backwards
ROLLING_SMOOTHING_SPEED_M_PER_S = 0.1


@njit(cache=True, error_model="numpy", fastmath=FAST)
def wind_up_coupling(windup, windup_rate, p, plate_offset):
    """Torque of the stages acting on the wind-up angle th_p - th_t directly, in N*m.

    Returns (torque, tangent stiffness, tangent damping, potential energy): the conventional
    damper k_td, c_td (doc/model.md s4) when the discrete model is off, plus the inner damper
    beyond its engage angle and the end stop beyond its angle (paper s2.2), plus the friction
    control plate (plate_torque) about ``plate_offset``.  The torque acts against the pump and
    drives the turbine.
    """
    torque = 0.0
    stiffness = 0.0
    damping = 0.0
    energy = 0.0
    if p[P_DISCRETE] == 0.0:
        k = p[P_CONV_STIFFNESS]
        torque += k * windup + p[P_CONV_DAMPING] * windup_rate
        stiffness += k
        damping += p[P_CONV_DAMPING]
        energy += 0.5 * k * windup * windup
    magnitude = abs(windup)
    sign = 1.0 if windup >= 0.0 else -1.0
    if p[P_INNER_ON] != 0.0 and magnitude > p[P_INNER_ANGLE]:
        over = magnitude - p[P_INNER_ANGLE]
        k = p[P_INNER_STIFFNESS]
        torque += sign * k * over + p[P_INNER_DAMPING] * windup_rate
        stiffness += k
        damping += p[P_INNER_DAMPING]
        energy += 0.5 * k * over * over
    if p[P_STOP_ON] != 0.0 and magnitude > p[P_STOP_ANGLE]:
        over = magnitude - p[P_STOP_ANGLE]
        k = p[P_STOP_STIFFNESS]
        torque += sign * k * over
        stiffness += k
        energy += 0.5 * k * over * over
    if p[P_PLATE_ON] != 0.0:
        t_plate, k_plate, e_plate = plate_torque(windup, windup_rate, plate_offset, p)
        torque += t_plate
        stiffness += k_plate
        energy += e_plate
    return torque, stiffness, damping, energy


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def plate_torque(windup, windup_rate, offset, p):
    """The friction control plate (doc/dmf.md): it turns freely within its clearance alpha about
    ``offset`` (the wind-up where it was last dragged, at the clearance's middle); beyond it, it
    is pushed and holds like a spring of k_p up to its friction torque T_p, then slides at T_p:
    play, then an elastic-perfectly-plastic (Jenkins) element.  Stick is the elastic range
    (T_p / k_p of wind-up), slip the plastic flow, decided at the step's end by drag_plate (a
    return map: backward Euler for the plastic flow, so L-stable and exact in steady sliding).
    Returns (torque, tangent stiffness, stored energy); at the friction limit the tangent is 0
    while the wind-up moves outwards."""
    e = windup - offset
    over = abs(e) - 0.5 * p[P_PLATE_CLEARANCE]
    if over <= 0.0:
        return 0.0, 0.0, 0.0
    k, limit = p[P_PLATE_STIFFNESS], p[P_PLATE_TORQUE]
    sign = 1.0 if e >= 0.0 else -1.0
    if k * over < limit or sign * windup_rate <= 0.0:  # holding (or unloading): the spring
        elastic = min(over, limit / k)
        return sign * k * elastic, k, 0.5 * k * elastic * elastic
    return sign * limit, 0.0, 0.5 * limit * limit / k  # pushed to T_p and moving on: sliding


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def drag_plate(windup, offset, p):
    """The plate after a step to ``windup``: where it was pushed beyond its friction torque it
    slid, its offset moved so that it holds T_p exactly.  Returns (new offset, the heat: T_p
    times the angle it slid, J)."""
    e = windup - offset
    reach = 0.5 * p[P_PLATE_CLEARANCE] + p[P_PLATE_TORQUE] / p[P_PLATE_STIFFNESS]
    if abs(e) <= reach:
        return offset, 0.0
    moved = e - reach if e > 0.0 else e + reach
    return offset + moved, p[P_PLATE_TORQUE] * abs(moved)


@njit(cache=True, error_model="numpy", fastmath=FAST)
def road_resistance_torque(vehicle_speed_rad_s, extra_torque, p):
    """T_r at the wheels, in N*m: rolling, aerodynamic and grade, plus a commanded extra."""
    rolling = 0.0
    if p[P_ROLLING_TORQUE] != 0.0:
        rolling = p[P_ROLLING_TORQUE] * math.tanh(vehicle_speed_rad_s * p[P_TYRE_RADIUS] / ROLLING_SMOOTHING_SPEED_M_PER_S)
    drag = p[P_DRAG_TORQUE_COEF] * vehicle_speed_rad_s * abs(vehicle_speed_rad_s)
    return rolling + drag + p[P_GRADE_TORQUE] + extra_torque


@njit(cache=True, error_model="numpy", fastmath=FAST)
def engine_pulsation_torque(theta_p, w_p, h, p):
    """The firing harmonics' torque over one step, N*m: sum of A_k cos(n_k theta_p + phi_k)
    averaged over the step's crank travel, taken as uniform at the start speed w_p (doc/model.md s5;
    engine.* parameters): A_k cos(n_k theta_mid + phi_k) sinc(n_k w_p h / 2)."""
    torque = 0.0
    theta_mid = theta_p + 0.5 * h * w_p
    for k in range(int(p[P_PULSE_COUNT])):
        n = p[P_PULSE_ORDER + k]
        half = 0.5 * n * w_p * h
        mean = math.sin(half) / half if abs(half) > 1e-8 else 1.0
        torque += p[P_PULSE_AMPLITUDE + k] * math.cos(n * theta_mid + p[P_PULSE_PHASE + k]) * mean
    return torque
