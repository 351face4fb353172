"""An independent continuous right-hand side of the model, for scipy's stiff solvers.

Written from doc/model.md directly, in the paper's own relative coordinates (x_i in the turbine
frame, with the frame term -R alpha_t), sharing no code with the fixed-step kernel.  It serves
two purposes: the tight-tolerance reference solution that the kernel's accuracy is measured
against, and the ``solve_ivp`` (Radau) baseline of the benchmark.

State Y = [theta (6), omega (6), x (J), x' (J), z (J)], inertias in the order
pump, turbine, gearbox, left wheel, right wheel, vehicle.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp
from scipy.sparse import lil_matrix

# the reference's own parameter vector, derived from the file's values here and not through
# layout.pack_parameters or Parameters' derived properties: an error in either shows up as a
# difference between kernel and reference instead of on both sides
(
    P_SPRINGS, P_RADIUS, P_ELEMENT_MASS, P_SEGMENT_STIFFNESS, P_SEGMENT_DAMPING, P_BETA,
    P_MU_S, P_MU_K, P_STRIBECK_VELOCITY, P_BRISTLE_STIFFNESS, P_BRISTLE_DAMPING,
    P_DISCRETE, P_CONSISTENT, P_CONV_STIFFNESS, P_CONV_DAMPING,
    P_INNER_ON, P_INNER_ANGLE, P_INNER_STIFFNESS, P_INNER_DAMPING, P_STOP_ON, P_STOP_ANGLE, P_STOP_STIFFNESS,
    P_I_PUMP, P_I_TURBINE, P_I_GEARBOX, P_I_WHEEL, P_I_VEHICLE,
    P_K_TURBINE_SHAFT, P_C_TURBINE_SHAFT, P_K_DRIVE_SHAFT, P_C_DRIVE_SHAFT, P_K_TYRE, P_C_TYRE,
    P_ROLLING_TORQUE, P_DRAG_TORQUE_COEF, P_GRADE_TORQUE, P_TYRE_RADIUS,
    _N,
) = range(38)


def _six_bodies(v) -> tuple[list[float], list[tuple[float, float]]]:
    """The paper's six bodies read from the stage list (its own reading, not model/stages.py's):
    the inertias before the damper (pump), between it and the first shaft (turbine), the
    gearbox's, a wheel's; the three shafts' (k, c) in order.  ValueError for another shape."""
    names = list(v["driveline.stages"])
    kinds = [v[f"driveline.{n}.kind"] for n in names]
    damper, first_shaft = kinds.index("damper"), kinds.index("shaft") if "shaft" in kinds else len(kinds)
    # inertias (and the clutch) only where they join the pump or the turbine
    shape = [k for i, k in enumerate(kinds) if not (k in ("inertia", "clutch") and i < first_shaft)]
    if shape != ["engine", "damper", "shaft", "gearbox", "differential", "shaft", "wheel", "shaft", "vehicle"] \
            or v[f"driveline.{names[kinds.index('differential')]}.sides"] != 2:
        raise ValueError(f"the reference knows the paper's six bodies only, not the stages {names}")
    pump = sum(v[f"driveline.{n}.inertia_kg_m2"] for n, k in zip(names[:damper], kinds) if k != "clutch")
    turbine = sum(v[f"driveline.{n}.inertia_kg_m2"] for n in names[damper + 1:first_shaft])
    gearbox = v[f"driveline.{names[kinds.index('gearbox')]}.inertia_kg_m2"]
    wheel = v[f"driveline.{names[kinds.index('wheel')]}.inertia_kg_m2"]
    shafts = [(v[f"driveline.{n}.stiffness_nm_per_rad"], v[f"driveline.{n}.damping_nms_per_rad"])
              for n, k in zip(names, kinds) if k == "shaft"]
    return [pump, turbine, gearbox, wheel], shafts


def reference_parameters(params: Parameters) -> np.ndarray:
    """doc/model.md's symbols from the parameter file's values (SI), for the functions below."""
    v = params.values
    J = v["arc_spring.elements"]
    p = np.zeros(_N)
    p[P_SPRINGS] = v["arc_spring.count"]
    p[P_RADIUS] = v["arc_spring.radius_m"]
    p[P_ELEMENT_MASS] = v["arc_spring.mass_kg"] / J  # m = m_spring / J (s1)
    p[P_SEGMENT_STIFFNESS] = (J + 1) * v["arc_spring.rate_n_per_m"]  # k: J + 1 segments in series
    p[P_SEGMENT_DAMPING] = (J + 1) * v["arc_spring.damping_ns_per_m"]
    p[P_BETA] = v["arc_spring.arc_angle_rad"] / J
    p[P_MU_S] = v["friction.static_coefficient"]
    p[P_MU_K] = v["friction.kinetic_coefficient"]
    p[P_STRIBECK_VELOCITY] = v["friction.stribeck_velocity_m_per_s"]
    p[P_BRISTLE_STIFFNESS] = v["friction.stiffness_per_m"]
    p[P_BRISTLE_DAMPING] = v["friction.damping_s_per_m"]
    p[P_DISCRETE] = v["damper.model"] == "discrete"
    p[P_CONSISTENT] = v["arc_spring.formulation"] == "consistent"
    p[P_CONV_STIFFNESS] = v["conventional.stiffness_nm_per_rad"]
    p[P_CONV_DAMPING] = v["conventional.damping_nms_per_rad"]
    p[P_INNER_ON] = v["inner_damper.enabled"]
    p[P_INNER_ANGLE] = v["inner_damper.engage_angle_rad"]
    p[P_INNER_STIFFNESS] = v["inner_damper.stiffness_nm_per_rad"]
    p[P_INNER_DAMPING] = v["inner_damper.damping_nms_per_rad"]
    p[P_STOP_ON] = v["end_stop.enabled"]
    p[P_STOP_ANGLE] = v["end_stop.angle_rad"]
    p[P_STOP_STIFFNESS] = v["end_stop.stiffness_nm_per_rad"]
    inertias, shafts = _six_bodies(v)
    p[P_I_PUMP], p[P_I_TURBINE], p[P_I_GEARBOX], p[P_I_WHEEL] = inertias
    r = v["vehicle.tyre_radius_m"]
    p[P_I_VEHICLE] = v["vehicle.mass_kg"] * r * r  # the car's mass seen at the wheels (s4)
    (p[P_K_TURBINE_SHAFT], p[P_C_TURBINE_SHAFT]), (p[P_K_DRIVE_SHAFT], p[P_C_DRIVE_SHAFT]), \
        (p[P_K_TYRE], p[P_C_TYRE]) = shafts
    weight = v["vehicle.mass_kg"] * v["road.gravity_m_per_s2"]
    p[P_ROLLING_TORQUE] = v["road.rolling_resistance_coefficient"] * weight * math.cos(v["road.grade_rad"]) * r
    p[P_DRAG_TORQUE_COEF] = 0.5 * v["road.air_density_kg_per_m3"] * v["road.drag_area_m2"] * r ** 3  # F = rho/2 CdA v^2
    p[P_GRADE_TORQUE] = weight * math.sin(v["road.grade_rad"]) * r
    p[P_TYRE_RADIUS] = r
    return p


from typing import TYPE_CHECKING

from .parameters import Parameters

if TYPE_CHECKING:  # the scenarios live above the model: a type only
    from ..inputs.scenarios import Scenario


@njit(cache=True, error_model="numpy")
def _dahl_friction(N, xd, z, p):
    """(f, z') of doc/model.md s2 for every element, given the normal forces N."""
    if p[P_MU_S] == 0.0:
        return np.zeros(xd.size), np.zeros(xd.size)
    g = ((p[P_MU_S] - p[P_MU_K]) * np.exp(-np.abs(xd) / p[P_STRIBECK_VELOCITY]) + p[P_MU_K]) / p[P_BRISTLE_STIFFNESS]
    zdot = xd - np.abs(xd) * z / g
    return -np.abs(N) * (p[P_BRISTLE_STIFFNESS] * z + p[P_BRISTLE_DAMPING] * zdot), zdot


@njit(cache=True, error_model="numpy")
def _damper_forces(y, p, J):
    """Segment forces F (J+1), friction f (J), zdot (J) and the pump/turbine torques."""
    R = p[P_RADIUS]
    k = p[P_SEGMENT_STIFFNESS]
    m = p[P_ELEMENT_MASS]
    ns = p[P_SPRINGS]
    w_t = y[7]
    x = y[12:12 + J]
    xd = y[12 + J:12 + 2 * J]
    z = y[12 + 2 * J:12 + 3 * J]
    ext = np.empty(J + 2)
    ext[0] = R * (y[0] - y[1])
    ext[1:J + 1] = x
    ext[J + 1] = 0.0
    extv = np.empty(J + 2)
    extv[0] = R * (y[6] - y[7])
    extv[1:J + 1] = xd
    extv[J + 1] = 0.0
    F = k * (ext[:-1] - ext[1:]) + p[P_SEGMENT_DAMPING] * (extv[:-1] - extv[1:])
    gamma = p[P_BETA] + (ext[2:] - ext[:-2]) / (2.0 * R)
    N = m * (R * w_t + xd) ** 2 / R + np.sin(gamma / 2.0) * (F[:-1] + F[1:])
    f, zdot = _dahl_friction(N, xd, z, p)
    tangential = np.cos(gamma / 2.0) * (F[:-1] - F[1:]) + f
    return F, f, zdot, tangential, ns * R * F[0], ns * R * (F[J] - np.sum(f))


@njit(cache=True, error_model="numpy")
def _consistent_damper_forces(y, p, J):
    """doc/model.md s6 from the nodes' places on the guide: the spring's ends on the flange edges
    that reach further in, chord segments, unilateral ends.  Same returns as _damper_forces."""
    R = p[P_RADIUS]
    beta = p[P_BETA]
    shrink = math.cos(beta / 2.0) ** 2  # chord over arc, once in the force and once at the flange
    k = p[P_SEGMENT_STIFFNESS] / shrink
    c = p[P_SEGMENT_DAMPING] / shrink
    m = p[P_ELEMENT_MASS]
    ns = p[P_SPRINGS]
    w_t = y[7]
    windup, windup_rate = y[0] - y[1], y[6] - y[7]
    x = y[12:12 + J]
    xd = y[12 + J:12 + 2 * J]
    z = y[12 + 2 * J:12 + 3 * J]
    drive = windup >= 0.0
    # arc places of the J + 2 nodes in the turbine frame, and their rates
    s = np.empty(J + 2)
    sd = np.empty(J + 2)
    s[0] = R * max(windup, 0.0)
    sd[0] = R * windup_rate if drive else 0.0
    s[1:J + 1] = R * beta * np.arange(1, J + 1) + x
    sd[1:J + 1] = xd
    s[J + 1] = R * beta * (J + 1) + R * min(windup, 0.0)
    sd[J + 1] = 0.0 if drive else R * windup_rate
    half = (s[1:] - s[:-1]) / (2.0 * R)  # delta_j / 2
    e = 2.0 * R * math.sin(beta / 2.0) - 2.0 * R * np.sin(half)  # l0 - l
    F = k * e - c * np.cos(half) * (sd[1:] - sd[:-1])
    for j in (0, J):
        if e[j] <= 0.0 or F[j] < 0.0:
            F[j] = 0.0
    tang = F * np.cos(half)
    push = F * np.sin(half)
    N = m * (R * w_t + xd) ** 2 / R + push[:-1] + push[1:]
    f, zdot = _dahl_friction(N, xd, z, p)
    tangential = tang[:-1] - tang[1:] + f
    if drive:
        t_pump, t_turb = ns * R * tang[0], ns * R * (tang[J] - np.sum(f))
    else:
        t_pump, t_turb = -ns * R * tang[J], -ns * R * (tang[0] + np.sum(f))
    return F, f, zdot, tangential, t_pump, t_turb


@njit(cache=True, error_model="numpy")
def _stage_torque(windup, rate, p):
    t = 0.0
    if p[P_DISCRETE] == 0.0:
        t += p[P_CONV_STIFFNESS] * windup + p[P_CONV_DAMPING] * rate
    a = abs(windup)
    sgn = 1.0 if windup >= 0.0 else -1.0
    if p[P_INNER_ON] != 0.0 and a > p[P_INNER_ANGLE]:
        t += sgn * p[P_INNER_STIFFNESS] * (a - p[P_INNER_ANGLE]) + p[P_INNER_DAMPING] * rate
    if p[P_STOP_ON] != 0.0 and a > p[P_STOP_ANGLE]:
        t += sgn * p[P_STOP_STIFFNESS] * (a - p[P_STOP_ANGLE])
    return t


@njit(cache=True, error_model="numpy")
def rhs(t, y, p, J, engine_torque, ratio, extra_resistance):
    """dY/dt of doc/model.md s1-4 (conventional model when J == 0)."""
    th = y[0:6]
    w = y[6:12]
    out = np.zeros_like(y)
    out[0:6] = w
    t_stage = _stage_torque(th[0] - th[1], w[0] - w[1], p)
    t_pump = t_stage
    t_turb = t_stage
    if J > 0:
        if p[P_CONSISTENT] != 0.0:
            F, f, zdot, tangential, tp, tt = _consistent_damper_forces(y, p, J)
        else:
            F, f, zdot, tangential, tp, tt = _damper_forces(y, p, J)
        t_pump += tp
        t_turb += tt
    t_ts = p[P_K_TURBINE_SHAFT] * (th[1] - th[2]) + p[P_C_TURBINE_SHAFT] * (w[1] - w[2])
    t_lds = 0.0
    t_rds = 0.0
    if ratio != 0.0:
        t_lds = p[P_K_DRIVE_SHAFT] * (th[2] / ratio - th[3]) + p[P_C_DRIVE_SHAFT] * (w[2] / ratio - w[3])
        t_rds = p[P_K_DRIVE_SHAFT] * (th[2] / ratio - th[4]) + p[P_C_DRIVE_SHAFT] * (w[2] / ratio - w[4])
    t_tl = p[P_K_TYRE] * (th[3] - th[5]) + p[P_C_TYRE] * (w[3] - w[5])
    t_tr = p[P_K_TYRE] * (th[4] - th[5]) + p[P_C_TYRE] * (w[4] - w[5])
    t_road = (p[P_ROLLING_TORQUE] * math.tanh(w[5] * p[P_TYRE_RADIUS] / 0.1)
              + p[P_DRAG_TORQUE_COEF] * w[5] * abs(w[5]) + p[P_GRADE_TORQUE] + extra_resistance)
    out[6] = (engine_torque - t_pump) / p[P_I_PUMP]
    out[7] = (t_turb - t_ts) / p[P_I_TURBINE]
    out[8] = (t_ts - ((t_lds + t_rds) / ratio if ratio != 0.0 else 0.0)) / p[P_I_GEARBOX]
    out[9] = (t_lds - t_tl) / p[P_I_WHEEL]
    out[10] = (t_rds - t_tr) / p[P_I_WHEEL]
    out[11] = (t_tl + t_tr - t_road) / p[P_I_VEHICLE]
    if J > 0:
        out[12:12 + J] = y[12 + J:12 + 2 * J]
        out[12 + J:12 + 2 * J] = tangential / p[P_ELEMENT_MASS] - p[P_RADIUS] * out[7]
        out[12 + 2 * J:12 + 3 * J] = zdot
    return out


@njit(cache=True, error_model="numpy")
def damper_torques(y, p, J):
    """(T_pump, T_turbine) at the state y, in N*m (doc/model.md s3; s6.4)."""
    t = _stage_torque(y[0] - y[1], y[6] - y[7], p)
    if J == 0:
        return t, t
    if p[P_CONSISTENT] != 0.0:
        _, _, _, _, tp, tt = _consistent_damper_forces(y, p, J)
    else:
        _, _, _, _, tp, tt = _damper_forces(y, p, J)
    return t + tp, t + tt


def jacobian_sparsity(J: int):
    """Which states each derivative depends on (for finite-difference Jacobians)."""
    n = 12 + 3 * J
    s = lil_matrix((n, n), dtype=np.int8)
    for i in range(6):
        s[i, 6 + i] = 1
    body = list(range(12))
    for row in range(6, 12):
        for col in body:
            s[row, col] = 1
    elems = list(range(12, n))
    for row in (6, 7):  # pump and turbine see every element (friction, F_1, F_{J+1})
        for col in elems:
            s[row, col] = 1
    for i in range(J):
        xi, vi, zi = 12 + i, 12 + J + i, 12 + 2 * J + i
        s[xi, vi] = 1
        for row in (vi, zi):
            for col in body:
                s[row, col] = 1
            for nb in (i - 2, i - 1, i, i + 1, i + 2):
                if 0 <= nb < J:
                    for col in (12 + nb, 12 + J + nb, 12 + 2 * J + nb):
                        s[row, col] = 1
        # the frame term -R alpha_t couples every element to every other
        for col in elems:
            s[vi, col] = 1
    return s.tocsr()


@dataclass
class ReferenceResult:
    time_s: np.ndarray
    damper_torque_pump_side_nm: np.ndarray
    states: np.ndarray
    wall_time_s: float
    rhs_evaluations: int
    damper_torque_turbine_side_nm: np.ndarray | None = None

    @property
    def real_time_factor(self) -> float:
        return (self.time_s[-1] - self.time_s[0]) / self.wall_time_s


def solve_reference(
    params: Parameters, scenario: Scenario, rtol: float = 1e-9, atol_scale: float = 1e-9,
    output_interval_s: float = 1e-4, method: str = "Radau",
) -> ReferenceResult:
    """Integrate a torque-step scenario with ``solve_ivp``; segments split at input changes."""
    if scenario.bench is not None:
        raise ValueError("the reference solver covers powertrain scenarios, not the test bench")
    p = reference_parameters(params)
    J = params.elements
    n = 12 + 3 * J
    y = np.zeros(n)
    ratio = params.overall_ratio(scenario.initial_gear)
    w_c = scenario.initial_vehicle_speed_m_per_s / params["vehicle.tyre_radius_m"]
    y[6:12] = [ratio * w_c] * 3 + [w_c] * 3
    # absolute tolerances per state kind: angles, speeds, displacements, velocities, bristles
    atol = np.empty(n)
    atol[0:6] = atol_scale
    atol[6:12] = atol_scale * 10
    atol[12:12 + J] = atol_scale * 1e-2
    atol[12 + J:12 + 2 * J] = atol_scale
    atol[12 + 2 * J:] = atol_scale * 1e-5
    sparsity = jacobian_sparsity(J) if J > 0 else None
    times = [0.0] + [s.time_s for s in scenario.steps if 0.0 < s.time_s < scenario.duration_s] + [scenario.duration_s]
    torques = [scenario.steps[0].engine_torque_nm if scenario.steps else 0.0]
    for s in scenario.steps:
        if 0.0 < s.time_s < scenario.duration_s:
            torques.append(s.engine_torque_nm)
    out_t, out_y = [], []
    evaluations = 0
    rhs(0.0, y, p, J, 0.0, ratio, 0.0)  # compile outside the timing
    start = time.perf_counter()
    for (t0, t1), te in zip(zip(times[:-1], times[1:]), torques):
        # sample numbers with a tolerance: 0.35 / 1e-3 is 349.99..., and a sample lost at a
        # segment's end shifted every later one by an interval
        first = math.ceil(t0 / output_interval_s - 1e-6)
        last = math.floor(t1 / output_interval_s + 1e-6)
        t_eval = np.clip(np.arange(first, last + 1) * output_interval_s, t0, t1)
        kwargs = {"jac_sparsity": sparsity} if sparsity is not None and method in ("Radau", "BDF") else {}
        sol = solve_ivp(rhs, (t0, t1), y, method=method, t_eval=t_eval, rtol=rtol, atol=atol,
                        args=(p, J, te, ratio, 0.0), **kwargs)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed: {sol.message}")
        evaluations += sol.nfev
        y = sol.y[:, -1].copy()
        keep = slice(1, None) if out_t else slice(None)
        out_t.append(sol.t[keep])
        out_y.append(sol.y[:, keep])
    wall = time.perf_counter() - start
    t_all = np.concatenate(out_t)
    y_all = np.concatenate(out_y, axis=1)
    torques = np.array([damper_torques(y_all[:, i], p, J) for i in range(y_all.shape[1])]).reshape(-1, 2)
    return ReferenceResult(t_all, torques[:, 0], y_all, wall, evaluations, torques[:, 1])


def _bench_windup(bench, t: float) -> tuple[float, float]:
    """The bench's prescribed wind-up and its rate at time t (scenarios.Bench), written here
    from its definition and not taken from the kernel."""
    w = 2.0 * math.pi * bench.frequency_hz
    windup = bench.mean_windup_rad - bench.amplitude_rad * math.cos(w * t)
    rate = bench.amplitude_rad * w * math.sin(w * t)
    for k, (a, b) in enumerate(bench.harmonics, start=1):
        windup += a * math.cos(k * w * t) + b * math.sin(k * w * t)
        rate += k * w * (b * math.cos(k * w * t) - a * math.sin(k * w * t))
    return windup, rate


def _bench_state(t: float, elements: np.ndarray, bench, J: int) -> np.ndarray:
    """The full state Y with both flanges where the bench holds them (turbine at its speed from
    angle 0, no angular acceleration) and the elements' states from ``elements``."""
    y = np.zeros(12 + 3 * J)
    windup, rate = _bench_windup(bench, t)
    y[1] = bench.speed_rad_per_s * t
    y[0] = y[1] + windup
    y[7] = bench.speed_rad_per_s
    y[6] = bench.speed_rad_per_s + rate
    y[12:] = elements
    return y


def solve_bench_reference(
    params: Parameters, scenario: Scenario, rtol: float = 1e-8, atol_scale: float = 1e-8,
    output_interval_s: float = 1e-3, method: str = "Radau", max_wall_s: float | None = None,
) -> ReferenceResult:
    """A bench scenario (both flanges prescribed, doc/model.md s5 experiment 2) with ``solve_ivp``:
    only the coils' states are integrated, Y_e = [x (J), x' (J), z (J)], from the frictionless
    static equilibrium of the starting wind-up (as ``Simulation.set_bench`` starts).  With the
    turbine at constant speed the frame term -R alpha_t vanishes.  ``max_wall_s``: give up
    (TimeoutError) beyond this much wall time.  Damper torques at every output instant."""
    bench = scenario.bench
    if bench is None:
        raise ValueError("solve_bench_reference takes a bench scenario")
    p = reference_parameters(params)
    J = params.elements
    if J == 0:
        raise ValueError("the bench reference needs the discrete damper (J > 0)")
    R = params["arc_spring.radius_m"]
    windup0, _ = _bench_windup(bench, 0.0)
    x_first, x_last = (max(R * windup0, 0.0), min(R * windup0, 0.0)) if params.consistent else (R * windup0, 0.0)
    elements = np.zeros(3 * J)
    elements[:J] = x_first + (x_last - x_first) * np.arange(1, J + 1) / (J + 1)
    atol = np.concatenate([np.full(J, atol_scale * 1e-2), np.full(J, atol_scale), np.full(J, atol_scale * 1e-5)])
    # the elements' rows of the full sparsity pattern
    full = jacobian_sparsity(J)
    sparsity = full[12:, 12:]
    deadline = None if max_wall_s is None else time.perf_counter() + max_wall_s

    def element_rhs(t, ye):
        if deadline is not None and time.perf_counter() > deadline:
            raise TimeoutError(f"the bench reference took longer than {max_wall_s} s")
        d = rhs(t, _bench_state(t, ye, bench, J), p, J, 0.0, 0.0, 0.0)
        d[12 + J:12 + 2 * J] += R * d[7]  # rhs's frame term for a free turbine; the bench's does not turn faster
        return d[12:]

    element_rhs(0.0, elements)  # compile outside the timing
    n_out = int(math.floor(scenario.duration_s / output_interval_s + 1e-6)) + 1
    t_eval = np.minimum(np.arange(n_out) * output_interval_s, scenario.duration_s)
    start = time.perf_counter()
    sol = solve_ivp(element_rhs, (0.0, scenario.duration_s), elements, method=method, t_eval=t_eval, rtol=rtol,
                    atol=atol, jac_sparsity=sparsity if method in ("Radau", "BDF") else None)
    wall = time.perf_counter() - start
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    states = np.array([_bench_state(t, sol.y[:, i], bench, J) for i, t in enumerate(sol.t)]).T
    torques = np.array([damper_torques(states[:, i], p, J) for i in range(states.shape[1])]).reshape(-1, 2)
    return ReferenceResult(sol.t, torques[:, 0], states, wall, sol.nfev, torques[:, 1])
