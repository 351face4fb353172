"""Engine-order isolation: how much of the firing pulsation reaches the gearbox (no ROS import).

Time domain, at steady points: the operating point of `linear.operating_point` (a mean torque
balanced at the wheels), then the firing harmonics switched on (``engine.*``, doc/model.md s5),
a settling time, and a measuring window.  Each quantity's order-n amplitude is its
least-squares projection on cos(n theta_p) and sin(n theta_p), theta_p the crank angle itself
(with a constant and a drift), so the window need not hold whole periods.

Linear, at the same points: the kernel's step linearised (`linear.step_jacobian`), its input
column dPhi/dT_e by a central difference, both mapped back to continuous time by the inverse
of the trapezoidal (Tustin) map; then H(j w) = (j w I - A)^-1 B at w = n Omega.

Transmissibility: the gearbox's speed amplitude over the engine's, at each order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..model.layout import pack_parameters
from .linear import one_step, operating_point, step_jacobian, variant_parameters, vehicle_speed_for
from ..model.parameters import Parameters
from ..units import rad_per_s_to_rpm, rpm_to_rad_per_s

POINTS = ("engine", "turbine", "gearbox", "wheels")  # whose speed amplitudes are reported
SETTLE_S = 2.0
FORCED_SETTLE_S = 1.0
WINDOW_S = 0.5


@dataclass
class SteadyResponse:
    engine_speed_rpm: float
    orders: list[float]
    speed_amplitude_rad_per_s: dict[str, list[float]]  # per point, per order
    torque_amplitude_nm: dict[str, list[float]]  # engine (T_e), damper (pump side), gearbox input (T_ts), wheels (T_lds + T_rds)
    linear_speed_amplitude_rad_per_s: dict[str, list[float]] = field(default_factory=dict)

    def transmissibility(self, linear: bool = False) -> list[float]:
        amp = self.linear_speed_amplitude_rad_per_s if linear else self.speed_amplitude_rad_per_s
        return [g / e if e > 0 else math.nan for g, e in zip(amp["gearbox"], amp["engine"])]


def _window_response(sim, buf, orders: list[float]) -> SteadyResponse:
    """The order amplitudes of the rows in ``buf`` (one window at one gear)."""
    J, r = sim.elements, buf.rows
    q, v = buf.q[:r], buf.v[:r]
    t, theta = buf.t[:r], q[:, 0]
    links = sim.driveline.links
    into_gearbox = [i for i, link in enumerate(links) if link.downstream == sim.driveline.gearbox]
    geared = [i for i, link in enumerate(links) if link.geared]
    shafts = np.array([sim.link_torques(q[i], v[i])[0] for i in range(r)])
    wheels = sim.wheel_indices
    speeds = {"engine": v[:, 0], "turbine": v[:, J + 1], "gearbox": v[:, sim.gearbox_index],
              "wheels": v[:, wheels].mean(axis=1)}
    torques = {"engine": buf.torque[:r, 2], "damper": buf.torque[:r, 0],
               "gearbox input": shafts[:, into_gearbox].sum(axis=1), "wheels": shafts[:, geared].sum(axis=1)}
    return SteadyResponse(
        engine_speed_rpm=rad_per_s_to_rpm(float(np.mean(v[:, 0]))), orders=orders,
        speed_amplitude_rad_per_s={k: [order_amplitude(theta, t, y, n) for n in orders] for k, y in speeds.items()},
        torque_amplitude_nm={k: [order_amplitude(theta, t, y, n) for n in orders] for k, y in torques.items()})


def order_amplitude(theta: np.ndarray, t: np.ndarray, y: np.ndarray, order: float) -> float:
    """|a + j b| of the least-squares fit y ~ c0 + c1 t + a cos(n theta) + b sin(n theta)."""
    basis = np.column_stack([np.ones_like(t), t - t.mean(), np.cos(order * theta), np.sin(order * theta)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return float(math.hypot(coef[2], coef[3]))


def _pulsed(params: Parameters) -> Parameters:
    return params.with_overrides({"engine.pulsation": True})


def steady_response(params: Parameters, gear: int, engine_speed_rpm: float, mean_torque_nm: float,
                    linear: bool = False, settle_s: float = SETTLE_S) -> SteadyResponse:
    """The order amplitudes at one steady engine speed (``params``'s engine.* harmonics)."""
    quiet = params.with_overrides({"engine.pulsation": False})
    point = operating_point(quiet, gear, vehicle_speed_for(quiet, gear, engine_speed_rpm), mean_torque_nm, settle_s)
    sim = point.sim
    orders = list(params["engine.orders"])
    lin: dict[str, list[float]] = {}
    if linear:
        lin = _linear_amplitudes(point, orders, list(params["engine.amplitudes_nm"]))
    sim.packed[:] = pack_parameters(_pulsed(params))
    sim.params = _pulsed(params)
    h = sim.time_step_s
    sim.advance(int(round(FORCED_SETTLE_S / h)))
    steps = int(round(WINDOW_S / h))
    buf = sim.record_buffers(steps + 2)
    sim.advance(steps, buf, 1, record_last=True)
    response = _window_response(sim, buf, orders)
    response.linear_speed_amplitude_rad_per_s = lin
    return response


def continuous_system(point) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of dx/dt = A x + B T_e about ``point``, from the kernel's step (module docstring)."""
    sim = point.sim
    h = sim.time_step_s
    a_step = step_jacobian(point)
    n = a_step.shape[0]
    eye = np.eye(n)
    a_cont = (2.0 / h) * (a_step - eye) @ np.linalg.inv(a_step + eye)
    base = np.concatenate([sim.q, sim.v, sim.z])
    delta = 1.0  # N*m: the map is affine in T_e
    b_step = (one_step(sim, base, delta) - one_step(sim, base, -delta)) / (2.0 * delta)
    b_cont = (eye - 0.5 * h * a_cont) @ b_step / h
    return a_cont, b_cont


def _linear_amplitudes(point, orders: list[float], amplitudes: list[float]) -> dict[str, list[float]]:
    a, b = continuous_system(point)
    sim = point.sim
    J = sim.elements
    n = sim.q.size
    omega = float(sim.v[0])
    index = {"engine": n + 0, "turbine": n + J + 1, "gearbox": n + sim.gearbox_index}
    wheels = [n + i for i in sim.wheel_indices]
    out: dict[str, list[float]] = {name: [] for name in POINTS}
    eye = np.eye(a.shape[0])
    for order, amplitude in zip(orders, amplitudes):
        response = np.linalg.solve(1j * order * omega * eye - a, b) * amplitude
        for name, i in index.items():
            out[name].append(float(abs(response[i])))
        out["wheels"].append(float(abs(np.mean(response[wheels]))))
    return out


def isolation_sweep(params: Parameters, gear: int, rpm: np.ndarray, mean_torque_nm: float,
                    variants: tuple[str, ...] = ("discrete", "conventional"), linear: bool = True,
                    progress=None) -> dict[str, list[SteadyResponse]]:
    """Steady points over ``rpm`` for each model ("discrete": the full model, friction and all;
    the linear response of the discrete model is its sticking limit)."""
    out: dict[str, list[SteadyResponse]] = {}
    for variant in variants:
        p = variant_parameters(params, "conventional") if variant == "conventional" else \
            params.with_overrides({"damper.model": "discrete"})
        rows = []
        for r in rpm:
            rows.append(steady_response(p, gear, float(r), mean_torque_nm, linear=linear))
            if progress is not None:
                progress(variant, float(r))
        out[variant] = rows
    return out


def run_up(params: Parameters, gear: int, rpm_low: float, rpm_high: float, mean_torque_nm: float,
           rate_rpm_per_s: float, window_s: float = 0.25) -> list[SteadyResponse]:
    """A slow run-up instead of steady points: from the operating point at ``rpm_low`` the road
    resistance is lowered so that the engine gains ``rate_rpm_per_s`` (the net torque the
    rigid powertrain needs for it), the harmonics on, until ``rpm_high``.  Each window of
    ``window_s`` is order-tracked by the crank angle (the drift term takes the ramp)."""
    quiet = params.with_overrides({"engine.pulsation": False})
    point = operating_point(quiet, gear, vehicle_speed_for(quiet, gear, rpm_low), mean_torque_nm)
    sim = point.sim
    ratio = params.overall_ratio(gear)
    coils = params["arc_spring.count"] * params["arc_spring.mass_kg"] * params["arc_spring.radius_m"] ** 2 \
        if params["damper.model"] == "discrete" else 0.0
    engine_side = params.driveline.inertia_to_gearbox_kg_m2() + coils
    inertia = engine_side + params.driveline.inertia_after_gearbox_kg_m2() / ratio ** 2
    net = inertia * rpm_to_rad_per_s(rate_rpm_per_s)
    from ..model.layout import IN_EXTRA_RESISTANCE

    sim.inputs[IN_EXTRA_RESISTANCE] = ratio * (mean_torque_nm - net)
    pulsed = _pulsed(params)
    sim.packed[:] = pack_parameters(pulsed)
    sim.params = pulsed
    h = sim.time_step_s
    steps = int(round(window_s / h))
    buf = sim.record_buffers(steps + 2)
    orders = list(params["engine.orders"])
    rows: list[SteadyResponse] = []
    limit = int(round(1.5 * (rpm_high - rpm_low) / rate_rpm_per_s / window_s)) + 4  # a stalled run-up ends too
    for _ in range(limit):
        buf.rows = 0
        sim.advance(steps, buf, 1)
        rows.append(_window_response(sim, buf, orders))
        if rows[-1].engine_speed_rpm >= rpm_high:
            break
    return rows
