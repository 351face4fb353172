"""What the friction step's order buys (issue 37; doc/integrator.md, "The friction step").

``integrator.friction_step`` chooses how a coil's friction is held over a substep:

- ``end``: |N_i| at the step's start, g(v) and the bristle's decay E at its end velocity
  (backward Euler on the stuck bristle; first order while the coil slides);
- ``midpoint``: |N_i| at the step's middle (N_i + h/2 dN_i/dt from the segments' rates) and g
  at the step's mean velocity, E still at the end velocity (friction.midpoint_sliding_terms):
  second order while the coil slides with its bristle saturated, backward Euler where it
  sticks.

The measurements, none asserted here (the tests check their own points):

- ``sliding_coil_error``: one coil's local error over one step against RK4 on the same ODE,
  with |N| and the push varying inside the step (the order in h);
- ``area_order``: a bench loop's area against the tolerance, the observed order fitted over
  several tolerances against 1/1000 of the default;
- ``paper_peak``: the paper run's peak torque;
- ``clutch_lock``: a slipping clutch whose mu_c rises with slip, its lock time against the
  closed form (the clutch takes the same ``friction_step``: model/clutch.py);
- ``tolerance_held``: whether the control holds the tolerance it claims, grid step by grid
  step, against a fine run started from the same state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..inputs.scenarios import Scenario, bench_hysteresis, paper_step
from ..model.clutch import Clutch
from ..model.kernel.estimate import error_estimate
from ..model.kernel.workspace import EL_N, EV_T_PUMP, EV_T_TURB, EV_WEIGHTS
from ..model.layout import P_BRISTLE_STIFFNESS, P_RADIUS, P_SPRINGS, S_MAX_ERROR, S_SUBSTEPS
from ..model.friction import midpoint_sliding_terms, sliding_terms, steady_deflection, stepped_friction
from ..model.parameters import Parameters, load_parameters
from ..model.simulation import Simulation
from ..runs.runner import run_scenario
from ..units import rpm_to_rad_per_s
from .accuracy import STRIBECK_CYCLES, bench_loop, tolerance

# the one-coil case: a coil of 10 g sliding at 5 cm/s on its guide (mu_s 0.12, V_c 1 cm/s,
# K_s 1e5 1/m, K_d 0.01 s/m), pressed by |N| = 200 +- 150 N at 300 Hz and pushed by
# 24 +- 40 N at 200 Hz: a coil's radial and spring forces vary inside a step as these do
COIL_MASS_KG, COIL_SPEED_M_PER_S = 0.01, 0.05
MU_S, STRIBECK_VELOCITY, BRISTLE_STIFFNESS, BRISTLE_DAMPING = 0.12, 0.01, 1e5, 0.01


def _push(t: float) -> float:
    return 200.0 * MU_S + 40.0 * math.sin(2 * math.pi * 200 * t + 1.0)


def _normal(t: float) -> float:
    return 200.0 + 150.0 * math.sin(2 * math.pi * 300 * t + 0.3)


def sliding_coil_error(mu_k: float, h: float, friction_step: str, substeps: int = 2000) -> float:
    """|v1 - v(h)| in m/s: the coil's velocity after one step h as the kernel steps it (the push
    at the step's middle, |N| at its start (end) or middle (midpoint), the friction from
    stepped_friction, v1 solved by Newton) against RK4 over ``substeps`` on
    m v' = F(t) - |N(t)| (K_s z + K_d z'), z' = v (1 - sign(v) z / g(v)) (paper Eq. 5)."""
    mass, v0, ks, kd, vc = COIL_MASS_KG, COIL_SPEED_M_PER_S, BRISTLE_STIFFNESS, BRISTLE_DAMPING, STRIBECK_VELOCITY

    def rate(t, v, z):
        zd = v - abs(v) * z / steady_deflection(v, MU_S, mu_k, vc, ks)
        return (_push(t) - _normal(t) * (ks * z + kd * zd)) / mass, zd

    z0 = steady_deflection(v0, MU_S, mu_k, vc, ks)  # sliding steadily at the start
    v, z, dt = v0, z0, h / substeps
    for j in range(substeps):
        t = j * dt
        a1, b1 = rate(t, v, z)
        a2, b2 = rate(t + dt / 2, v + dt / 2 * a1, z + dt / 2 * b1)
        a3, b3 = rate(t + dt / 2, v + dt / 2 * a2, z + dt / 2 * b2)
        a4, b4 = rate(t + dt, v + dt * a3, z + dt * b3)
        v, z = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4), z + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
    midpoint = friction_step == "midpoint"
    normal = _normal(0.5 * h) if midpoint else _normal(0.0)
    v1 = v0
    for _ in range(50):
        terms = (midpoint_sliding_terms(v0, v1, h, MU_S, mu_k, 1 / vc, ks) if midpoint
                 else sliding_terms(v1, h, MU_S, mu_k, 1 / vc, ks))
        f, df, _ = stepped_friction(normal, z0, v1, h, *terms, ks, kd)
        dv = -(mass * (v1 - v0) - h * (_push(0.5 * h) + f)) / (mass - h * df)
        v1 += dv
        if abs(dv) < 1e-14:
            break
    return abs(v1 - v)


@dataclass
class AreaOrder:
    friction_step: str
    engine_speed_rpm: float
    mu_k_over_mu_s: float
    scales: tuple[float, ...]  # x the parameter file's tolerance
    area_errors_rel: tuple[float, ...]  # against the reference, 1/1000 of the tolerance
    reference_area_j: float
    order: float  # the slope of log |error| against log tolerance, least squares
    substeps: tuple[int, ...]


def area_order(params: Parameters, friction_step: str, engine_speed_rpm: float, mu_k_over_mu_s: float,
               scales=(1.0, 0.3, 0.1), reference_scale: float = 1e-3) -> AreaOrder:
    """The bench loop's area at each tolerance against 1/1000 of it (with a Stribeck drop: the
    means over cycles 2 to STRIBECK_CYCLES, as the grid), and the order fitted to them."""
    mu_s = float(params["friction.static_coefficient"])
    p = params.with_overrides({"integrator.friction_step": friction_step,
                               "friction.kinetic_coefficient": mu_s * mu_k_over_mu_s})
    cycles = STRIBECK_CYCLES if mu_k_over_mu_s != 1.0 else None
    reference = bench_loop(p.with_overrides(tolerance(p, reference_scale)), engine_speed_rpm, cycles=cycles)
    loops = [bench_loop(p.with_overrides(tolerance(p, s)), engine_speed_rpm, cycles=cycles) for s in scales]
    errors = tuple(loop.area_j / reference.area_j - 1.0 for loop in loops)
    slope = float(np.polyfit(np.log(scales), np.log(np.abs(errors) + 1e-300), 1)[0])
    return AreaOrder(friction_step, engine_speed_rpm, mu_k_over_mu_s, tuple(scales), errors, reference.area_j, slope,
                     tuple(int(loop.result.stats["substeps"]) for loop in loops))


def paper_peak(params: Parameters, friction_step: str, elements: int = 10) -> tuple[float, int]:
    """The paper run's peak damper torque (N*m) and substeps over its first 0.3 s."""
    p = params.with_overrides({"integrator.friction_step": friction_step, "arc_spring.elements": elements})
    r = run_scenario(p, paper_step(p, 0.3), record_interval_s=1e-3)
    return float(r.stats["peak_damper_torque_nm"]), int(r.stats["substeps"])


# the clutch case (test/model/test_clutch.py's bench): the engine side so heavy that it holds
# its speed, the output one inertia J_d (hub and gearbox 1e-6 kg m^2 each), neutral, no
# damping; mu_c from 0.15 at no slip to 0.45 at 100 rad/s, so that the capacity C0 + C1 s
# moves with the slip; the engagement 0.3 (1250 N), r_eff 0.1013 m, 2 faces
CLUTCH_DISC_KG_M2, CLUTCH_SLIP_RAD_PER_S, CLUTCH_ENGAGEMENT = 0.1, 100.0, 0.3
CLUTCH_MU, CLUTCH_TOP_SLIP = (0.15, 0.45), 100.0


def clutch_lock_closed_form() -> float:
    """s: the lock of J ds/dt = -(C0 + C1 s) from s0, t = J / C1 ln(1 + C1 s0 / C0), with J the
    disc's and the hub's and gearbox's 1e-6 kg m^2 each."""
    face = 1250.0 * 0.1013 * 2
    c0 = CLUTCH_MU[0] * face
    c1 = (CLUTCH_MU[1] - CLUTCH_MU[0]) / CLUTCH_TOP_SLIP * face
    inertia = CLUTCH_DISC_KG_M2 + 2e-6
    return inertia / c1 * math.log(1.0 + c1 * CLUTCH_SLIP_RAD_PER_S / c0)


def clutch_lock(grid_step_s: float, friction_step: str, seconds: float = 0.3) -> float:
    """s: when the clutch of the case above locks, a tick of ``grid_step_s`` at a time."""
    overrides = {"clutch.friction_coefficient": list(CLUTCH_MU), "clutch.slip_speed_rad_per_s": [0.0, CLUTCH_TOP_SLIP],
                 "driveline.engine.inertia_kg_m2": 1.0e7, "driveline.disc.inertia_kg_m2": CLUTCH_DISC_KG_M2,
                 "driveline.hub.inertia_kg_m2": 1e-6, "driveline.gearbox.inertia_kg_m2": 1e-6,
                 "damper.model": "conventional", "conventional.damping_nms_per_rad": 0.0,
                 "driveline.input_shaft.damping_nms_per_rad": 0.0, "integrator.time_step_s": grid_step_s,
                 "integrator.friction_step": friction_step}
    sim = Simulation(load_parameters(overrides=[f"{k}={v}" for k, v in overrides.items()]))
    sim.start(Scenario("slip", seconds, initial_gear=0))
    clutch = Clutch(sim, engagement=CLUTCH_ENGAGEMENT)
    clutch.slip_from(CLUTCH_SLIP_RAD_PER_S)
    n = int(round(seconds / grid_step_s))
    buf = sim.record_buffers(n + 2)
    for k in range(n):
        clutch.tick(0.0, CLUTCH_ENGAGEMENT, 1, buf, 1, record_last=k == n - 1)
    if len(clutch.log.locks) != 1:
        raise RuntimeError(f"the clutch locked {len(clutch.log.locks)} times in {seconds} s, not once")
    return clutch.log.locks[0]


# what a grid step's error is largest in (tolerance_held)
STATE_PARTS = ("element displacement", "element velocity", "bristle state", "body angle", "body speed")


@dataclass
class ToleranceHeld:
    case: str
    friction_step: str
    ratios: np.ndarray  # per grid step: the weighed error over the tolerance its substeps were held to
    estimates: np.ndarray  # per grid step: the largest estimate the control kept in it, in tolerances
    substeps_per_step: np.ndarray  # per grid step: the substeps it took
    largest_in: np.ndarray  # per grid step: the index into STATE_PARTS of the error's largest part
    grid_step_s: float
    worst: dict  # the grid step with the largest ratio: its index, substeps, and the coils' velocities
    # (m/s) and bristle states (m) at its start ("v0", "z0"), its end ("v1", "z1") and the fine run's end
    # ("v_fine", "z_fine"), and |N_i| (N)

    @property
    def substeps(self) -> int:
        return int(self.substeps_per_step.sum())

    def over(self, limit: float = 1.0) -> float:
        """The share of grid steps whose error exceeds ``limit`` x their substeps' tolerance."""
        return float(np.mean(self.ratios > limit))


def _weighed_parts(sim: Simulation, q, v, z, bristle_weight: float) -> np.ndarray:
    """The largest weighed difference between sim's state and (q, v, z) in each of STATE_PARTS,
    N*m: the step doubling's own measure (kernel/estimate.error_estimate, with the weights of the
    last advance), given the fine state in that part and sim's own elsewhere."""
    n, J = q.shape[0], z.shape[0]
    own, fine = np.concatenate((sim.q, sim.v, sim.z)), np.concatenate((q, v, z))
    coils, bodies = np.arange(1, J + 1), np.array([0, *range(J + 1, n)])
    indices = (coils, n + coils, 2 * n + np.arange(J), bodies, n + bodies)  # in STATE_PARTS' order
    weights, elem = sim.workspace[5][EV_WEIGHTS:], sim.workspace[1]
    parts = np.zeros(len(STATE_PARTS))
    for k, part in enumerate(indices):
        whole = own.copy()
        whole[part] = fine[part]
        parts[k] = error_estimate(sim.q, sim.v, sim.z, whole, weights, elem, bristle_weight, sim.packed)
    return parts


def tolerance_held(params: Parameters, case: str, friction_step: str, grid_steps: int | None = None,
                   reference_scale: float = 1e-4) -> ToleranceHeld:
    """Whether the control holds its tolerance: each grid step of the controlled run against a
    run at ``reference_scale`` x the tolerance started from the same state (so its difference is
    that grid step's own error, not one carried from before), weighed as the estimate weighs it
    (``_weighed_parts``), over the sum of the tolerances its substeps were held to (atol + rtol x
    the torque scale at the step's end, kernel/estimate.torque_scale; the substeps' errors
    add up along the step).  A ratio above 1: the error estimate let more through than the
    tolerance.  ``case``: "paper" (the paper run's 0.3 s), or an engine speed in rpm for the
    bench loop at mu_s 0.2, mu_k 0.8 mu_s (bench.cycles cycles of 0.5 s).  The run's
    ``largest_error_estimate`` statistic is reset at every grid step, to read each one's own."""
    p = params.with_overrides({"integrator.friction_step": friction_step, **tolerance(params, 1.0)})
    if case == "paper":
        scenario = paper_step(p, 0.3)
    else:
        p = p.with_overrides({"friction.static_coefficient": 0.2, "friction.kinetic_coefficient": 0.16})
        scenario = bench_hysteresis(p, rpm_to_rad_per_s(float(case)))
    sim, ref = Simulation(p), Simulation(p.with_overrides(tolerance(p, reference_scale)))
    sim.start(scenario)
    ref.start(scenario)
    bristle_weight = float(sim.packed[P_SPRINGS] * sim.packed[P_RADIUS] * sim.packed[P_BRISTLE_STIFFNESS])
    atol, rtol = float(p["integrator.absolute_tolerance_nm"]), float(p["integrator.relative_tolerance"])
    of_engine = p["integrator.relative_to"] == "damper_or_engine_torque"
    h = sim.time_step_s
    steps = int(round(scenario.duration_s / h)) if grid_steps is None else grid_steps
    changes = {int(round(s.time_s / h)): s.engine_torque_nm for s in scenario.steps}
    ratios, estimates = np.zeros(steps), np.zeros(steps)
    taken, largest = np.zeros(steps, dtype=int), np.zeros(steps, dtype=int)
    J, worst = sim.elements, {"ratio": -1.0}
    for k in range(steps):
        if k in changes:
            sim.engine_torque_nm = ref.engine_torque_nm = changes[k]
        ref.q[:], ref.v[:], ref.z[:], ref.bench[:] = sim.q, sim.v, sim.z, sim.bench
        ref.step_count = sim.step_count
        ref.forget_history()
        before, v0, z0 = sim.stats[S_SUBSTEPS], sim.v[1:J + 1].copy(), sim.z.copy()
        sim.stats[S_MAX_ERROR] = 0.0
        sim.advance(1)
        ref.advance(1)
        ev = sim.workspace[5]
        scale = max(abs(ev[EV_T_PUMP]), abs(ev[EV_T_TURB]), abs(sim.engine_torque_nm) if of_engine else 0.0)
        parts = _weighed_parts(sim, ref.q, ref.v, ref.z, bristle_weight)
        taken[k] = int(sim.stats[S_SUBSTEPS] - before)
        ratios[k] = parts.max() / (taken[k] * (atol + rtol * scale))
        estimates[k] = sim.stats[S_MAX_ERROR]
        largest[k] = int(np.argmax(parts))
        if ratios[k] > worst["ratio"]:
            worst = {"ratio": ratios[k], "grid_step": k, "substeps": int(taken[k]),
                     "v0": v0, "v1": sim.v[1:J + 1].copy(), "v_fine": ref.v[1:J + 1].copy(), "z0": z0,
                     "z1": sim.z.copy(), "z_fine": ref.z.copy(), "normal": np.abs(sim.workspace[1][EL_N, :J])}
    return ToleranceHeld(case, friction_step, ratios, estimates, taken, largest, h, worst)
