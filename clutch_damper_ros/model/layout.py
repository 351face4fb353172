"""Index layout of the compiled kernel's arrays: parameter vector, state, inputs, ledger.

State vectors q (angles, displacements) and v (their rates) have J + 1 + N entries: 0 pump
theta_p (the stages before the damper), 1..J element x_i (relative, turbine frame, doc/model.md
s1; the outer spring's, then those of the springs nested in it, P_NESTED), then the N bodies of the driveline's dense block in the order of driveline.stages
(model/stages.py), the first the damper's output theta_t.  The default: J+1 turbine (hub),
J+2 gearbox, J+3 and J+4 the wheels, J+5 the vehicle.  The friction states z_i are a separate
vector of length J.
"""

from __future__ import annotations

import math

import numpy as np

from .parameters import Parameters
from .stages import Driveline

# parameter vector ------------------------------------------------------------------------------
(
    P_SPRINGS, P_RADIUS, P_ELEMENT_MASS, P_SEGMENT_STIFFNESS, P_BETA,
    P_MU_S, P_MU_K, P_STRIBECK_VELOCITY, P_BRISTLE_STIFFNESS, P_BRISTLE_DAMPING,
    P_DISCRETE, P_CONV_STIFFNESS, P_CONV_DAMPING,
    P_INNER_ON, P_INNER_ANGLE, P_INNER_STIFFNESS, P_INNER_DAMPING,
    P_STOP_ON, P_STOP_ANGLE, P_STOP_STIFFNESS,
    P_I_PUMP, P_BLOCK_SIZE, P_BLOCK_LINKS, P_BLOCK_GEARBOX,
    P_ROLLING_TORQUE, P_DRAG_TORQUE_COEF, P_GRADE_TORQUE, P_TYRE_RADIUS,
    P_FRICTION_PASSES, P_FRICTION_TOL, P_SEGMENT_DAMPING,
    P_CONSISTENT, P_CHORD_STIFFNESS, P_CHORD_DAMPING,
    P_ERROR_CONTROL, P_RELATIVE_TOLERANCE, P_ABSOLUTE_TOLERANCE_NM,
    P_ERROR_ESTIMATE, P_TOLERANCE_OF_ENGINE, P_HOLD_GRID_STEP_AT_KINK, P_BRISTLE_ON_RAMP, P_FRICTION_MIDPOINT,
    P_COARSEN_BY_ORDER, P_PULSE_COUNT,
) = range(44)
# the engine's firing harmonics (engine.*): up to PULSE_MAX orders, amplitudes and phases
PULSE_MAX = 4
P_PULSE_ORDER = P_PULSE_COUNT + 1
P_PULSE_AMPLITUDE = P_PULSE_ORDER + PULSE_MAX
P_PULSE_PHASE = P_PULSE_AMPLITUDE + PULSE_MAX
# the friction clutch (model/clutch.py) while locked: its capacity now (0: no clutch, never
# checked) and the disc's share J_d / (J_e + J_d) of the pump inertia; a grid point where the
# torque that keeps it locked, J_d/J T_e + J_e/J T_pump, exceeds the capacity ends the call
P_CLUTCH_CAPACITY = P_PULSE_PHASE + PULSE_MAX
P_CLUTCH_DISC_SHARE = P_CLUTCH_CAPACITY + 1
# a clutch after the damper (model/block_clutch.py) between the block's bodies 0 and 1: 1 if there
# is one; 1 while it is locked (the block's matrices join the two, kernel/driveline.py); the torque
# it passes from body 0 to body 1 while it slips, N*m.  Locked, the torque that keeps it locked is
# (J_1 T_0 - J_0 T_1) / (J_0 + J_1), T_a the torque on body a from the damper and the links.
P_CLUTCH_IN_BLOCK = P_CLUTCH_DISC_SHARE + 1
P_CLUTCH_LOCKED = P_CLUTCH_IN_BLOCK + 1
P_CLUTCH_TORQUE = P_CLUTCH_LOCKED + 1
# the friction control plate (control_plate.*, powertrain.wind_up_coupling): on, its friction
# torque (N*m), the clearance it turns freely within (rad), its stiffness until it slides (N*m/rad)
P_PLATE_ON = P_CLUTCH_TORQUE + 1
P_PLATE_TORQUE = P_PLATE_ON + 1
P_PLATE_CLEARANCE = P_PLATE_TORQUE + 1
P_PLATE_STIFFNESS = P_PLATE_CLEARANCE + 1
# the springs nested in the outer one (arc_spring.springs after the first; kernel/nested.py): how
# many (up to NESTED_MAX), then per spring NESTED_WIDTH entries: its elements J_c, its free angle
# phi (rad), element mass m_c (kg), chord stiffness and damping k_c, c_c (N/m, N*s/m), element
# arc angle beta_c (rad).  Their elements follow the outer spring's in q, v and z, one chain
# after the other, before the block's bodies; so the state's J counts them all.
NESTED_MAX = 2
N_COILS, N_FREE_ANGLE, N_MASS, N_CHORD_STIFFNESS, N_CHORD_DAMPING, N_BETA, NESTED_WIDTH = range(7)
P_NESTED_COUNT = P_PLATE_STIFFNESS + 1
P_NESTED = P_NESTED_COUNT + 1
P_NESTED_ELEMENTS = P_NESTED + NESTED_MAX * NESTED_WIDTH  # all the nested chains' elements
N_PARAMS = P_NESTED_ELEMENTS + 1
# the driveline's dense block (model/stages.py), after the N_PARAMS fixed entries: P_BLOCK_SIZE
# bodies' inertias, then their roles (stages.ROLE_*), then P_BLOCK_LINKS links of LINK_WIDTH:
# upstream body, downstream body, stiffness, damping, geared (1: upstream at gearbox / G + offset;
# every geared link starts at the body P_BLOCK_GEARBOX, -1 without one)
LINK_UP, LINK_DOWN, LINK_K, LINK_C, LINK_GEARED, LINK_WIDTH = range(6)

# inputs held over a call -----------------------------------------------------------------------
IN_ENGINE_TORQUE, IN_EXTRA_RESISTANCE, IN_OVERALL_RATIO, IN_DIFF_OFFSET, IN_GEARBOX_TORQUE, IN_WHEEL_TORQUE, N_INPUTS = range(7)
# IN_GEARBOX_TORQUE acts on the gearbox, IN_WHEEL_TORQUE on each wheel: the synchroniser of a
# gear shift (gearshift.py); their work counts as input work.

# prescribed test-bench motion (doc/model.md s1: turbine driven, alpha_t prescribed) ---------------
# theta_t = offset + w0 t, theta_p = theta_t + mean + rate t - amp cos(wf t) + sum_k (a_k cos(k wf t)
# + b_k sin(k wf t)): a measured stroke as a Fourier series (identification/loops.py), up to
# BENCH_HARMONICS_MAX terms; offset and rate hold both flange speeds from a given state (the
# damper-only FMU, Simulation.hold_flange_speeds)
B_ON, B_SPEED, B_MEAN, B_AMPLITUDE, B_ANGULAR_FREQ, B_HARMONICS, B_TURBINE_OFFSET, B_WINDUP_RATE, B_SERIES = range(9)
BENCH_HARMONICS_MAX = 16
N_BENCH = B_SERIES + 2 * BENCH_HARMONICS_MAX

# energy ledger, J and J/s --------------------------------------------------------------------
(
    L_INPUT_WORK, L_ROAD_WORK, L_VISCOUS_DISSIPATION, L_FRICTION_WORK, L_REDIRECTION_WORK,
    L_KINETIC, L_POTENTIAL, L_BRISTLE,
    L_FRICTION_HEAT, L_SHIFT_RELEASE, L_PLATE_HEAT,
    N_LEDGER,
) = range(12)
LEDGER_NAMES = (
    "input_work_j", "road_work_j", "viscous_dissipation_j", "friction_work_j", "redirection_work_j",
    "kinetic_energy_j", "spring_energy_j", "bristle_energy_j", "friction_heat_j", "shift_release_j", "plate_heat_j",
)
# shift_release_j: drive-shaft spring energy let go when a shift unloads the shafts (neutral);
# plate_heat_j: the friction control plate's, T_p times the angle it was dragged

# step statistics -------------------------------------------------------------------------------
S_STEPS, S_SOLVES, S_SECOND_PASSES, S_MAX_ITERATIONS, S_PEAK_TORQUE, S_PEAK_TIME = range(6)
# consistent formulation (doc/model.md s6): seconds each spring end had a gap to its flange edges,
# the end next to element 1 (pushed by the pump in drive) and the one next to element J; and the
# most negative damper torque (coast)
S_LIFTED_FIRST_END, S_LIFTED_LAST_END, S_MIN_TORQUE, S_MIN_TIME = range(6, 10)
# error control (kernel/control.py): substeps taken, refused, at the finest level with the
# estimate still above tolerance; the smallest substep (s); the largest error estimate of an
# accepted step (1 = the tolerance); the most substeps in one grid step; the controller's level
(S_SUBSTEPS, S_REFUSED, S_AT_FLOOR, S_MIN_STEP, S_MAX_ERROR, S_MAX_SUBSTEPS_PER_STEP, S_LEVEL) = range(10, 17)
# the divided-difference estimate's history (kernel/control.py): accepted points held, the last
# two substeps' sizes, the inputs they were taken with; substeps estimated by step doubling
(S_HISTORY, S_H_OLDER, S_H_LAST, S_HIST_TE, S_HIST_EXTRA, S_HIST_RATIO, S_HIST_GEAR, S_HIST_WHEEL, S_DOUBLED,
 S_AT_KINK, N_STATS) = range(17, 28)
# S_AT_KINK: substeps kept over their tolerance where the wind-up crossed 0 (control.KINK_LEVEL)
ESTIMATE_STEP_DOUBLING, ESTIMATE_DIVIDED_DIFFERENCES = 0.0, 1.0
# a spring end counts as lifted when its gap exceeds this (below it is rounding of a free chain)
LIFT_GAP_M = 1e-9


def pack_parameters(params: Parameters) -> np.ndarray:
    """The kernel's parameter vector from a validated set (SI units)."""
    v = params.values
    p = np.zeros(N_PARAMS)
    p[P_SPRINGS] = v["arc_spring.count"]
    p[P_RADIUS] = v["arc_spring.radius_m"]
    p[P_ELEMENT_MASS] = params.element_mass_kg
    p[P_SEGMENT_STIFFNESS] = params.segment_stiffness_n_per_m
    p[P_SEGMENT_DAMPING] = params.segment_damping_ns_per_m
    p[P_BETA] = params.element_arc_angle_rad
    p[P_CONSISTENT] = 1.0 if params.consistent else 0.0
    p[P_CHORD_STIFFNESS] = params.chord_stiffness_n_per_m
    p[P_CHORD_DAMPING] = params.chord_damping_ns_per_m
    p[P_MU_S] = v["friction.static_coefficient"]
    p[P_MU_K] = v["friction.kinetic_coefficient"]
    p[P_STRIBECK_VELOCITY] = v["friction.stribeck_velocity_m_per_s"]
    p[P_BRISTLE_STIFFNESS] = v["friction.stiffness_per_m"]
    p[P_BRISTLE_DAMPING] = v["friction.damping_s_per_m"]
    p[P_DISCRETE] = 1.0 if v["damper.model"] == "discrete" else 0.0
    p[P_CONV_STIFFNESS] = v["conventional.stiffness_nm_per_rad"]
    p[P_CONV_DAMPING] = v["conventional.damping_nms_per_rad"]
    p[P_INNER_ON] = 1.0 if v["inner_damper.enabled"] else 0.0
    p[P_INNER_ANGLE] = v["inner_damper.engage_angle_rad"]
    p[P_INNER_STIFFNESS] = v["inner_damper.stiffness_nm_per_rad"]
    p[P_INNER_DAMPING] = v["inner_damper.damping_nms_per_rad"]
    p[P_STOP_ON] = 1.0 if v["end_stop.enabled"] else 0.0
    p[P_STOP_ANGLE] = v["end_stop.angle_rad"]
    p[P_STOP_STIFFNESS] = v["end_stop.stiffness_nm_per_rad"]
    driveline = params.driveline
    p[P_I_PUMP] = driveline.pump_inertia_kg_m2
    p[P_BLOCK_SIZE] = len(driveline.bodies)
    p[P_BLOCK_LINKS] = len(driveline.links)
    p[P_BLOCK_GEARBOX] = driveline.gearbox  # where the geared links start (stages.build_driveline)
    mass, r = v["vehicle.mass_kg"], v["vehicle.tyre_radius_m"]
    weight = mass * v["road.gravity_m_per_s2"]
    p[P_ROLLING_TORQUE] = v["road.rolling_resistance_coefficient"] * weight * math.cos(v["road.grade_rad"]) * r
    p[P_DRAG_TORQUE_COEF] = 0.5 * v["road.air_density_kg_per_m3"] * v["road.drag_area_m2"] * r**3
    p[P_GRADE_TORQUE] = weight * math.sin(v["road.grade_rad"]) * r
    p[P_TYRE_RADIUS] = r
    p[P_FRICTION_PASSES] = v["integrator.friction_passes"]
    p[P_FRICTION_TOL] = v["integrator.friction_tolerance"]
    p[P_ERROR_CONTROL] = 1.0 if v["integrator.error_control"] else 0.0
    p[P_ERROR_ESTIMATE] = ESTIMATE_DIVIDED_DIFFERENCES if v["integrator.error_estimate"] == "divided_differences" else 0.0
    p[P_RELATIVE_TOLERANCE] = v["integrator.relative_tolerance"]
    p[P_TOLERANCE_OF_ENGINE] = 1.0 if v["integrator.relative_to"] == "damper_or_engine_torque" else 0.0
    p[P_HOLD_GRID_STEP_AT_KINK] = 1.0 if v["integrator.hold_at_zero_windup"] == "grid_step" else 0.0
    p[P_BRISTLE_ON_RAMP] = 1.0 if v["integrator.bristle_estimate"] == "ramp" else 0.0
    p[P_FRICTION_MIDPOINT] = 1.0 if v["integrator.friction_step"] == "midpoint" else 0.0
    p[P_COARSEN_BY_ORDER] = 1.0 if v["integrator.coarsening"] == "by_order" else 0.0
    p[P_ABSOLUTE_TOLERANCE_NM] = v["integrator.absolute_tolerance_nm"]
    if v["engine.pulsation"]:
        orders = v["engine.orders"]
        p[P_PULSE_COUNT] = len(orders)
        for k, (order, amplitude, phase) in enumerate(zip(orders, v["engine.amplitudes_nm"], v["engine.phases_rad"])):
            p[P_PULSE_ORDER + k], p[P_PULSE_AMPLITUDE + k], p[P_PULSE_PHASE + k] = order, amplitude, phase
    p[P_CLUTCH_DISC_SHARE] = driveline.disc_inertia_kg_m2 / driveline.pump_inertia_kg_m2  # capacity: model/clutch.py
    if v["control_plate.enabled"]:
        p[P_PLATE_ON] = 1.0
        p[P_PLATE_TORQUE] = v["control_plate.friction_torque_nm"]
        p[P_PLATE_CLEARANCE] = v["control_plate.clearance_rad"]
        p[P_PLATE_STIFFNESS] = v["control_plate.stiffness_nm_per_rad"]
    nested = params.nested_springs
    p[P_NESTED_COUNT] = len(nested)
    for c, spring in enumerate(nested):
        base = P_NESTED + NESTED_WIDTH * c
        p[base + N_COILS], p[base + N_FREE_ANGLE], p[base + N_MASS] = spring.elements, spring.free_angle_rad, spring.element_mass_kg
        p[base + N_CHORD_STIFFNESS], p[base + N_CHORD_DAMPING] = spring.chord_stiffness_n_per_m, spring.chord_damping_ns_per_m
        p[base + N_BETA] = spring.element_arc_angle_rad
    p[P_NESTED_ELEMENTS] = sum(spring.elements for spring in nested)
    if driveline.clutch_after_damper:
        p[P_CLUTCH_IN_BLOCK] = p[P_CLUTCH_LOCKED] = 1.0  # locked until model/block_clutch.py lets it slip
    return np.concatenate([p, pack_block(driveline)])


def pack_block(driveline: Driveline) -> np.ndarray:
    """The dense block's entries of the parameter vector (after N_PARAMS; the fixed part's
    P_BLOCK_SIZE and P_BLOCK_LINKS say how many bodies and links): inertias, roles, links."""
    bodies, links = driveline.bodies, driveline.links
    tail = [body.inertia_kg_m2 for body in bodies] + [float(body.role) for body in bodies]
    for link in links:
        tail += [link.upstream, link.downstream, link.stiffness_nm_per_rad, link.damping_nms_per_rad,
                 1.0 if link.geared else 0.0]
    return np.array(tail, dtype=float)


def block_size(packed: np.ndarray) -> int:
    """The dense block's bodies in a parameter vector."""
    return int(packed[P_BLOCK_SIZE])


def state_size(elements: int, packed: np.ndarray) -> int:
    """Entries of q and v: the pump, J elements, the dense block's bodies."""
    return elements + 1 + block_size(packed)
