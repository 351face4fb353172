"""What the checks of the spring in both directions (doc/model.md s6) measure: free runs from a
wound-up start, the engine side's angular momentum, segment compressions over a run, and a
bench loop's loading and unloading branches.  The tests and doc/scripts/measure_both_directions.py
take them from here.  No ROS import."""

from __future__ import annotations

import numpy as np

from ..model.parameters import Parameters, load_parameters
from ..model.nested_springs import nested_rest_displacements
from ..model.simulation import Result, Simulation
from ..units import kmh_to_m_per_s
from .measures import last_cycle

# every dissipation off: friction, coil damping, every shaft's damping (the default's stages)
CONSERVATIVE = {"friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0,
                "arc_spring.damping_ns_per_m": 0.0,
                **{key: 0.0 for key in load_parameters().values if key.endswith(".damping_nms_per_rad")
                   and key.startswith("driveline.")}}


def wound_up_start(p: Parameters, gear: int, windup_rad: float, speed_rad_per_s: float | None = None) -> Simulation:
    """A Simulation rolling at 40 km/h (or with the engine side at ``speed_rad_per_s`` in
    neutral), the pump ``windup_rad`` ahead, the coils at rest in their static equilibrium."""
    sim = Simulation(p)
    sim.set_rolling(kmh_to_m_per_s(40.0), gear)
    J, R = p.elements, p["arc_spring.radius_m"]  # the outer spring's coils; any nested ones after them
    if speed_rad_per_s is not None:
        sim.v[sim.engine_side_indices] = speed_rad_per_s
    sim.q[0] = windup_rad
    x = R * windup_rad
    first, last = (max(x, 0.0), min(x, 0.0)) if p.consistent else (x, 0.0)
    sim.q[1:J + 1] = first + (last - first) * np.arange(1, J + 1) / (J + 1)
    sim.q[J + 1:sim.elements + 1] = nested_rest_displacements(p.nested_springs, R, windup_rad)
    return sim


def free_run(formulation: str, time_step_s: float, gear: int = 3, speed_rad_per_s: float | None = None,
             duration_s: float = 0.5, **changes) -> tuple[Parameters, Result]:
    """The default parameters in ``formulation`` with ``changes``, left alone from a 0.1 rad
    wind-up for ``duration_s``, every grid step recorded."""
    p = load_parameters().with_overrides({"arc_spring.formulation": formulation,
                                          "integrator.time_step_s": time_step_s, **changes})
    sim = wound_up_start(p, gear, 0.1, speed_rad_per_s)
    steps = int(round(duration_s / time_step_s))
    buf = sim.record_buffers(steps + 2)
    sim.advance(steps, buf, 1, record_last=True)
    return p, buf.to_result(sim, "free run", 0.0)


def engine_side_momentum(p: Parameters, r: Result) -> np.ndarray:
    """Pump, coils, turbine and gearbox, in kg m^2/s per row: in neutral nothing outside acts on them."""
    ns, R, m = p["arc_spring.count"], p["arc_spring.radius_m"], p["arc_spring.mass_kg"] / p["arc_spring.elements"]
    w = r.speeds_rad_per_s
    coils = ns * m * R * (r.element_velocity_m_per_s + R * w[:, 1:2]).sum(axis=1)
    bodies = p.driveline.bodies[:p.driveline.gearbox + 1]  # w's columns 1 ... : the block's bodies
    momentum = p.driveline.pump_inertia_kg_m2 * w[:, 0]
    for b, body in enumerate(bodies):
        momentum = momentum + body.inertia_kg_m2 * w[:, 1 + b]
    return momentum + coils


def run_segment_compressions(p: Parameters, r: Result) -> np.ndarray:
    """x_before - x_after for every segment and row (> 0: compressed), the ends on the flange
    edges that reach further in (doc/model.md s6.1) or, in the paper, at x_0 = R w and x_{J+1} = 0
    (measures.segment_compressions for one row)."""
    R = p["arc_spring.radius_m"]
    w = r.windup_rad[:, None]
    x = r.element_displacement_m
    first = R * np.maximum(w, 0.0) if p.consistent else R * w
    last = R * np.minimum(w, 0.0) if p.consistent else np.zeros_like(w)
    nodes = np.hstack([first, x, last])
    return nodes[:, :-1] - nodes[:, 1:]


def loop_branches(r: Result, frequency_hz: float):
    """The last cycle's (wind-up, torque, loading branch, unloading branch); a branch maps a
    wind-up angle to the torque there."""
    rows = last_cycle(r, frequency_hz)
    w, torque = r.windup_rad[rows], r.damper_torque_pump_side_nm[rows]
    rate = np.gradient(w, r.time_s[rows])
    up, down = rate > 0, rate < 0

    def branch(mask, at):
        order = np.argsort(w[mask])
        return np.interp(at, w[mask][order], torque[mask][order])

    return w, torque, lambda at: branch(up, at), lambda at: branch(down, at)
