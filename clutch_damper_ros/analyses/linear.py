"""Modes of the powertrain: the kernel's own step, linearised about an operating point (no ROS import).

The state X = (q, v, z) (layout.py: J + 1 + N angles and positions, their rates, J bristles) goes
one integrator step h to Phi(X).  Its Jacobian A = dPhi/dX comes from central differences of
the kernel itself (no second set of equations).  The kernel's implicit midpoint / trapezoidal
step maps a linear system's eigenvalue s to lambda = (1 + s h/2) / (1 - s h/2), so the inverse
(Tustin) map s = (2/h)(lambda - 1)/(lambda + 1) gives the continuous eigenvalues exactly for the
linear part, whatever h: frequency f = |Im s| / 2 pi, damping ratio zeta = -Re s / |s|.

The operating point: rolling in ``gear`` at ``vehicle_speed`` under a mean engine torque that
a road resistance balances at the wheels (as on a chassis dynamometer), held until the
transient has died away.  The discrete model has two limits there (doc/model.md s2):

- ``sticking``: the coils rest on their guides; a small motion only deflects the Dahl bristles,
  whose stiffness (about K_s |N_i|) is in the loop.  Central differences across v = 0 average
  the two sides of the |v| kink, which leaves exactly the bristle spring;
- ``sliding``: the coils slide; Coulomb friction then has no incremental stiffness, which the
  linearisation gets with mu_s = mu_k = 0 (the friction force is constant, only its mean acts).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.layout import IN_DIFF_OFFSET, IN_ENGINE_TORQUE, IN_EXTRA_RESISTANCE, IN_OVERALL_RATIO
from ..model.parameters import Parameters
from ..model.simulation import Simulation, body_names
from ..units import rad_per_s_to_rpm, rpm_to_rad_per_s

SETTLE_S = 3.0
LINEARISATION_STEP_S = 2.5e-4  # the step whose map is linearised (Tustin: exact for the linear part at any step)
LIMITS = ("sticking", "sliding")


@dataclass(frozen=True)
class Mode:
    damped_frequency_hz: float  # Im(s) / 2 pi: the ringing one sees
    undamped_frequency_hz: float  # |s| / 2 pi: the natural frequency omega_n of the same mode
    damping_ratio: float
    inertias: dict[str, float]  # |modal speed| per inertia, the largest of all bodies and coils = 1
    coils: np.ndarray  # |modal speed| per coil element (relative to the turbine), same scale
    eigenvalue: complex  # s, 1/s

    @property
    def main_inertias(self) -> list[str]:
        """The inertias moving at least 30 % of the mode's largest motion, largest first."""
        moving = [(a, n) for n, a in self.inertias.items() if a >= 0.3]
        return [n for a, n in sorted(moving, reverse=True)]

    def describe(self) -> str:
        coils = float(self.coils.max()) if self.coils.size else 0.0
        where = ", ".join(self.main_inertias) or "coils only"
        return (f"{self.damped_frequency_hz:9.3f} Hz damped, {self.undamped_frequency_hz:9.3f} Hz undamped, "
                f"zeta {self.damping_ratio:6.3f}  moves: {where}") + (
            f"; coils up to {coils:.2f}" if self.coils.size else "")


@dataclass
class OperatingPoint:
    params: Parameters
    gear: int
    vehicle_speed_m_per_s: float
    mean_torque_nm: float
    sim: Simulation

    @property
    def engine_speed_rpm(self) -> float:
        return rad_per_s_to_rpm(float(self.sim.v[0]))


def linearisation_parameters(params: Parameters) -> Parameters:
    """``params`` stepped as the linearisation needs: fixed steps (a step map that is smooth in
    the state: the error control's choices are not) of at most LINEARISATION_STEP_S."""
    return params.with_overrides({"integrator.error_control": False,
                                  "integrator.time_step_s": min(params["integrator.time_step_s"], LINEARISATION_STEP_S)})


def operating_point(params: Parameters, gear: int, vehicle_speed_m_per_s: float, mean_torque_nm: float = 0.0,
                    settle_s: float = SETTLE_S) -> OperatingPoint:
    """Rolling steadily under ``mean_torque_nm``, balanced by a road resistance G T at the wheels
    (in fixed steps: ``linearisation_parameters``)."""
    params = linearisation_parameters(params)
    sim = Simulation(params)
    sim.set_rolling(vehicle_speed_m_per_s, gear)
    sim.engine_torque_nm = mean_torque_nm
    sim.inputs[IN_EXTRA_RESISTANCE] = params.overall_ratio(gear) * mean_torque_nm
    steps = int(round(settle_s / sim.time_step_s))
    if steps:
        sim.advance(steps)
    return OperatingPoint(params, gear, vehicle_speed_m_per_s, mean_torque_nm, sim)


def _state(sim: Simulation) -> np.ndarray:
    return np.concatenate([sim.q, sim.v, sim.z])


def _scales(sim: Simulation) -> np.ndarray:
    """Perturbation per state: well above the solver's tolerances, well inside the bristles'
    linear range (mu_s / K_s ~ 1 um)."""
    n, J = sim.q.size, sim.z.size
    R = sim.params["arc_spring.radius_m"]
    q = np.full(n, 1e-7)  # rad
    q[1:J + 1] = 1e-7 * R  # m
    v = np.full(n, 1e-5)
    v[1:J + 1] = 1e-5 * R
    return np.concatenate([q, v, np.full(J, 1e-10)])


def one_step(sim: Simulation, x: np.ndarray, torque_change_nm: float = 0.0, resistance_change_nm: float = 0.0) -> np.ndarray:
    """Phi(x): one kernel step from the state x at the simulation's time and inputs (the engine
    torque changed by ``torque_change_nm``, the extra road resistance by ``resistance_change_nm``);
    the simulation is left as it was."""
    n = sim.q.size
    saved = (sim.q.copy(), sim.v.copy(), sim.z.copy(), sim.ledger.copy(), sim.stats.copy(), sim.step_count,
             sim.time_s, sim.inputs.copy())
    try:
        sim.q[:], sim.v[:], sim.z[:] = x[:n], x[n:2 * n], x[2 * n:]
        sim.inputs[IN_ENGINE_TORQUE] += torque_change_nm
        sim.inputs[IN_EXTRA_RESISTANCE] += resistance_change_nm
        sim.advance(1)
        return _state(sim)
    finally:
        sim.q[:], sim.v[:], sim.z[:] = saved[0], saved[1], saved[2]
        sim.ledger[:], sim.stats[:] = saved[3], saved[4]
        sim.step_count, sim.time_s = saved[5], saved[6]
        sim.inputs[:] = saved[7]


def damper_torque_at(sim: Simulation, x: np.ndarray) -> float:
    """T_1, the damper torque on the pump side (doc/model.md Eq. 8), at the state x with the
    simulation's inputs (the kernel's own evaluation); the simulation is left as it was."""
    from ..model.kernel.step import evaluate_state
    from ..model.kernel.workspace import EV_T_PUMP, LG_PLATE

    n, J = sim.q.size, sim.z.size
    seg, elem, vec, ev = (a.copy() for a in (sim.workspace[0], sim.workspace[1], sim.workspace[3], sim.workspace[5]))
    inputs = sim.inputs
    evaluate_state(x[:n].copy(), x[n:2 * n].copy(), x[2 * n:2 * n + J].copy(), inputs[IN_ENGINE_TORQUE],
                   inputs[IN_EXTRA_RESISTANCE], inputs[IN_OVERALL_RATIO], inputs[IN_DIFF_OFFSET], sim.ledger[LG_PLATE],
                   sim.packed, sim.bench,
                   seg, elem, ev, vec, sim.workspace[-1])
    return float(ev[EV_T_PUMP])


def step_jacobian(point: OperatingPoint) -> np.ndarray:
    """A = dPhi/dX of one kernel step at the operating point, by central differences."""
    sim = point.sim
    base = _state(sim)
    scale = _scales(sim)
    out = np.empty((base.size, base.size))
    for j in range(base.size):
        e = np.zeros(base.size)
        e[j] = scale[j]
        out[:, j] = (one_step(sim, base + e) - one_step(sim, base - e)) / (2.0 * scale[j])
    return out


def modes(point: OperatingPoint, min_frequency_hz: float = 0.05) -> list[Mode]:
    """The oscillatory modes (one per complex pair), lowest frequency first."""
    sim = point.sim
    h = sim.time_step_s
    n, J = sim.q.size, sim.z.size
    lam, vectors = np.linalg.eig(step_jacobian(point))
    s = (2.0 / h) * (lam - 1.0) / (lam + 1.0)
    body = sim.body_indices
    names = body_names(sim.driveline)
    found = []
    for k in np.argsort(np.abs(s.imag)):
        if s[k].imag <= 0.0 or s[k].imag / (2.0 * math.pi) < min_frequency_hz:
            continue
        speeds = vectors[n:2 * n, k]
        bodies = np.abs(speeds[body])
        coils = np.abs(speeds[1:J + 1] - sim.params["arc_spring.radius_m"] * speeds[J + 1]) / sim.params[
            "arc_spring.radius_m"] if J else np.zeros(0)  # coil speed along the arc as an angle, relative to the turbine
        top = max(float(bodies.max()), float(coils.max()) if coils.size else 0.0) or 1.0
        found.append(Mode(damped_frequency_hz=float(s[k].imag / (2.0 * math.pi)),
                          undamped_frequency_hz=float(abs(s[k]) / (2.0 * math.pi)), damping_ratio=float(-s[k].real / abs(s[k])),
                          inertias={name: float(a / top) for name, a in zip(names, bodies)},
                          coils=coils / top, eigenvalue=complex(s[k])))
    return found


def damper_mode(point: OperatingPoint, below_hz: float = 60.0) -> tuple[float, float]:
    """(damped frequency in Hz, its twist) of the mode that twists the damper most per unit of the
    bodies' largest motion, |w_p - w_t| / max |w_body|, below ``below_hz`` (the coils' own modes
    lie above).  The resonance a damper is tuned by (INSTALLATIONS.md: a clutch-disc damper puts
    it at 1200-2400 rpm of the 2nd order, a DMF below idle)."""
    sim = point.sim
    h, n, J = sim.time_step_s, sim.q.size, sim.z.size
    lam, vectors = np.linalg.eig(step_jacobian(point))
    s = (2.0 / h) * (lam - 1.0) / (lam + 1.0)
    best, frequency = -1.0, math.nan
    for k in range(s.size):
        f = s[k].imag / (2.0 * math.pi)
        if not 0.05 < f < below_hz:
            continue
        speeds = vectors[n:2 * n, k]
        twist = abs(speeds[0] - speeds[J + 1]) / np.abs(speeds[sim.body_indices]).max()
        if twist > best:
            best, frequency = float(twist), float(f)
    return frequency, best


def limit_parameters(params: Parameters, limit: str) -> Parameters:
    """The parameters of one linearisation limit (module docstring)."""
    if limit not in LIMITS:
        raise ValueError(f"unknown limit {limit!r}: one of {', '.join(LIMITS)}")
    if limit == "sliding":
        return params.with_overrides({"friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0})
    return params


VARIANTS = ("conventional", "discrete sticking", "discrete sliding")


def variant_parameters(params: Parameters, variant: str) -> Parameters:
    """``conventional`` (doc/model.md s4), or the discrete model in one of its two limits."""
    if variant == "conventional":
        return params.with_overrides({"damper.model": "conventional"})
    model, _, limit = variant.partition(" ")
    if model != "discrete" or limit not in LIMITS:
        raise ValueError(f"unknown variant {variant!r}: one of {', '.join(VARIANTS)}")
    return limit_parameters(params.with_overrides({"damper.model": "discrete"}), limit)


def vehicle_speed_for(params: Parameters, gear: int, engine_speed_rpm: float) -> float:
    """The vehicle speed at which ``gear`` turns the engine at ``engine_speed_rpm``."""
    ratio = params.overall_ratio(gear)
    if ratio == 0.0:
        raise ValueError("neutral (gear 0) ties no engine speed to a vehicle speed: choose a gear")
    return rpm_to_rad_per_s(engine_speed_rpm) / ratio * params["vehicle.tyre_radius_m"]


def driveline_modes(found: list[Mode]) -> list[Mode]:
    """The modes in which an inertia moves (not the coils alone)."""
    return [m for m in found if m.main_inertias]


@dataclass(frozen=True)
class Crossing:
    variant: str
    mode_index: int  # among the driveline modes, lowest = 0
    order: float
    engine_speed_rpm: float
    frequency_hz: float


def campbell(params: Parameters, gear: int, rpm: np.ndarray, orders: list[float], mean_torque_nm: float,
             variants: tuple[str, ...] = VARIANTS, modes_per_variant: int = 3,
             settle_s: float = SETTLE_S) -> tuple[dict[str, np.ndarray], list[Crossing]]:
    """Driveline mode frequencies (variant -> array rpm x mode, NaN where fewer modes) and the
    critical speeds where a mode meets an engine order (f = order rpm / 60), interpolated
    linearly between grid speeds."""
    rpm = np.asarray(rpm, dtype=float)
    table: dict[str, np.ndarray] = {}
    crossings: list[Crossing] = []
    for variant in variants:
        p = variant_parameters(params, variant)
        freq = np.full((rpm.size, modes_per_variant), np.nan)
        for i, r in enumerate(rpm):
            point = operating_point(p, gear, vehicle_speed_for(p, gear, r), mean_torque_nm, settle_s)
            found = driveline_modes(modes(point))[:modes_per_variant]
            freq[i, :len(found)] = [m.damped_frequency_hz for m in found]
        table[variant] = freq
        for k in range(modes_per_variant):
            for order in orders:
                gap = freq[:, k] - order * rpm / 60.0
                for i in range(rpm.size - 1):
                    if np.isfinite(gap[i]) and np.isfinite(gap[i + 1]) and gap[i] * gap[i + 1] <= 0.0 and gap[i] != gap[i + 1]:
                        w = gap[i] / (gap[i] - gap[i + 1])
                        at = rpm[i] + w * (rpm[i + 1] - rpm[i])
                        crossings.append(Crossing(variant, k, float(order), float(at), float(order * at / 60.0)))
    return table, crossings
