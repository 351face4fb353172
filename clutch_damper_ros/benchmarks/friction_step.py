"""What the friction step's order buys (issue 37; doc/integrator.md, "The friction step").

``integrator.friction_step`` chooses how a coil's friction is held over a substep:

- ``end``: |N_i| at the step's start, g(v) and the bristle's decay E at its end velocity
  (backward Euler on the stuck bristle; first order while the coil slides);
- ``midpoint``: |N_i| at the step's middle (N_i + h/2 dN_i/dt from the segments' rates) and g
  at the step's mean velocity, E still at the end velocity (friction.midpoint_sliding_terms):
  second order while the coil slides with its bristle saturated, backward Euler where it
  sticks.

Three measurements, none asserted here (the tests check their own points):

- ``sliding_coil_error``: one coil's local error over one step against RK4 on the same ODE,
  with |N| and the push varying inside the step (the order in h);
- ``area_order``: a bench loop's area against the tolerance, the observed order fitted over
  several tolerances against 1/1000 of the default;
- ``paper_peak``: the paper run's peak torque;
- ``clutch_lock``: a slipping clutch whose mu_c rises with slip, its lock time against the
  closed form (the clutch takes the same ``friction_step``: model/clutch.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..inputs.scenarios import Scenario, paper_step
from ..model.clutch import Clutch
from ..model.friction import midpoint_sliding_terms, sliding_terms, steady_deflection, stepped_friction
from ..model.parameters import Parameters, load_parameters
from ..model.simulation import Simulation
from ..runs.runner import run_scenario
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
