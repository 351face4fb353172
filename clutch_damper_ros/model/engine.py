"""The engine as its control unit sees it (no ROS import): the net torque on the crank, computed
once per publish tick from the crank speed at the tick's start and held over it, as an engine
ECU's torque model runs at a fixed rate (``engine.model: combustion``; ``torque_source`` keeps
the command as the torque, as before).

    T = T_comb + T_starter - T_drag

* **Drag** (motoring friction, pumping): T_drag = (c_0 + c_1 w) min(1, w / w_r), w >= 0, with
  c_0, c_1 from the friction mean effective pressure of a 2.0 l four-cylinder (FMEP about
  0.7 bar at idle to 1.4 bar at 6000 rpm, Heywood, *Internal Combustion Engine Fundamentals*,
  2nd ed., ch. 13: T = FMEP V_d / 4 pi) and ramped to 0 at standstill over w_r = 5 rad/s, so
  that a stopped engine stays stopped instead of rocking on a held Coulomb torque.
* **Combustion** (running only): the larger of the driver's demand and the idle governor's,
  clamped to [0, full load(w)] (a table against speed, linear between its points, constant
  beyond them). A demand below 0 is a fuel cut: combustion 0, the drag alone brakes. Ticks
  clamped by the full-load curve are counted.
* **Idle governor**: PI on the speed error, T_gov = k_p (w_idle - w) + k_i \\int (w_idle - w) dt,
  within [0, T_gov,max] (the idle controller's torque reserve: what air and ignition can add at
  idle, not the full load), the integral held while the output is clamped (conditional
  integration, against wind-up).
* **Starter**: from a start request, T_starter = T_s0 (1 - w / w_free), w < w_free, the usual
  linear torque-speed line of a DC starter motor, until the engine runs above the cut-out
  speed.  Fuel is injected from the firing speed on: the engine is then running.
* **Stall**: a running engine below the stall speed with the starter out stops firing (state
  ``stalled``, counted); a new start request cranks it again.

States: off, cranking, running, stalled.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..units import rpm_to_rad_per_s
from .parameters import Parameters

DRAG_RAMP_RAD_PER_S = 5.0


@dataclass
class EngineLog:
    """What the engine did over a run: counts, and when it started and stalled [s]."""

    clamped_ticks: int = 0
    starts: list[float] = field(default_factory=list)  # when firing began
    stalls: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class FullLoad:
    """The full-load curve (engine.full_load_*): torque [N*m] against crank speed [rad/s],
    linear between its points, constant beyond them."""

    speed_rad_per_s: np.ndarray
    torque_nm: np.ndarray

    @classmethod
    def of(cls, params: Parameters) -> "FullLoad":
        return cls(rpm_to_rad_per_s(np.asarray(params["engine.full_load_speed_rpm"], dtype=float)),
                   np.asarray(params["engine.full_load_torque_nm"], dtype=float))

    def __call__(self, w: float) -> float:
        return float(np.interp(w, self.speed_rad_per_s, self.torque_nm))

    def demand(self, pedal: float, w: float) -> float:
        """A pedal's torque demand: its share (clamped to 0 ... 1) of full load at ``w``."""
        return min(max(pedal, 0.0), 1.0) * self(w)


class Engine:
    """One engine; :meth:`torque` once per tick."""

    def __init__(self, params: Parameters, state: str = "off"):
        v = params.values
        self.c0, self.c1 = v["engine.drag_nm"], v["engine.drag_nms_per_rad"]
        self.full_load = FullLoad.of(params)
        self.idle = rpm_to_rad_per_s(v["engine.idle_speed_rpm"])
        self.kp, self.ki = v["engine.governor_kp_nms_per_rad"], v["engine.governor_ki_nm_per_rad"]
        self.governor_max = v["engine.governor_max_torque_nm"]
        self.starter_torque = v["engine.starter_torque_nm"]
        self.starter_free = rpm_to_rad_per_s(v["engine.starter_free_speed_rpm"])
        self.firing = rpm_to_rad_per_s(v["engine.firing_speed_rpm"])
        self.cutout = rpm_to_rad_per_s(v["engine.starter_cutout_rpm"])
        self.stall = rpm_to_rad_per_s(v["engine.stall_speed_rpm"])
        self.state = state
        self.integral = 0.0  # of the speed error, rad
        self.starter_on = False
        self.log = EngineLog()
        if state == "running":  # already idling: the integral that holds idle against the drag
            self.integral = self.drag(self.idle) / self.ki if self.ki > 0.0 else 0.0

    def drag(self, w: float) -> float:
        if w <= 0.0:
            return 0.0
        return (self.c0 + self.c1 * w) * min(1.0, w / DRAG_RAMP_RAD_PER_S)

    def request_start(self) -> None:
        """Turn the key: crank an engine that is off or stalled (a running one ignores it)."""
        if self.state in ("off", "stalled"):
            self.state = "cranking"
            self.starter_on = True
            self.integral = 0.0

    def torque(self, w: float, demand_nm: float, dt: float, t: float) -> float:
        """The net crank torque for the tick from ``t`` of length ``dt`` at crank speed ``w``."""
        if self.state == "cranking" and w >= self.firing:
            self.state = "running"
            self.log.starts.append(t)
        if self.state == "running" and not self.starter_on and w < self.stall:
            self.state = "stalled"
            self.log.stalls.append(t)
        if self.starter_on and self.state == "running" and w >= self.cutout:
            self.starter_on = False
        starter = self.starter_torque * max(0.0, 1.0 - w / self.starter_free) if self.starter_on else 0.0
        combustion = 0.0
        if self.state == "running":
            error = self.idle - w
            limit = self.full_load(w)
            unclamped = self.kp * error + self.ki * self.integral
            governor = min(unclamped, self.governor_max)
            wanted = max(demand_nm, governor) if demand_nm >= 0.0 else 0.0
            combustion = min(max(wanted, 0.0), limit)
            if wanted > limit:
                self.log.clamped_ticks += 1
            in_charge = governor >= demand_nm  # the governor, not the driver, sets the torque
            clamped_low, clamped_high = unclamped <= 0.0, unclamped >= min(limit, self.governor_max)
            if in_charge and (not (clamped_low or clamped_high) or (clamped_low and error > 0.0)
                              or (clamped_high and error < 0.0)):
                self.integral += error * dt  # conditional integration: never further into a clamp
        return combustion + starter - self.drag(w)


def engine_for(params: Parameters, scenario) -> Engine | None:
    """The engine of a run with ``scenario`` (inputs.scenarios.Scenario, or None), or None: the
    command is the torque.  A run without a scenario (the node on its commands) starts rolling,
    the engine running; so does a scenario that starts at speed without a key turn."""
    if scenario is None:
        return Engine(params, "running") if params["engine.model"] == "combustion" else None
    if scenario.bench is not None or not (scenario.combustion or params["engine.model"] == "combustion"):
        return None
    at_speed = (scenario.initial_engine_speed_rad_per_s or 0.0) > 0.0 or scenario.initial_vehicle_speed_m_per_s > 0.0
    return Engine(params, "running" if scenario.key_on_s is None and at_speed else "off")


def engine_tick(engine: Engine, scenario, sim, demand_nm: float, dt: float, speed: float | None = None,
                pedal: float | None = None) -> float:
    """The engine's net torque for the tick of ``dt`` that ``sim`` (model.simulation.Simulation)
    starts now, at crank ``speed`` (default the pump's: no clutch slipping); the scenario's key
    turned at its ``key_on_s``.  A ``pedal`` (0 ... 1 of full load at the speed) replaces the
    torque demand."""
    t = sim.time_s
    key_on = scenario.key_on_s if scenario is not None else None
    if key_on is not None and t + 1e-12 >= key_on and engine.state == "off":
        engine.request_start()
    w = float(sim.v[0]) if speed is None else speed
    if pedal is not None:
        demand_nm = engine.full_load.demand(pedal, w)
    return engine.torque(w, demand_nm, dt, t)

