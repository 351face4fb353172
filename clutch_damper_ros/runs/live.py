"""The live run: the simulation advanced one publish tick at a time (no ROS import).

The node, the offline recording (`clutch-damper simulate --record`) and the re-simulation of a
recorded bag all drive the model through this one class, so that the same inputs at the same
ticks give bit-identical outputs.  One tick = ``steps_per_tick`` integrator steps with the
inputs held (1 / publish_rate_hz of simulated time).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..model.clutch import clutch_for
from ..model.engine import FullLoad, engine_for, engine_tick
from ..model.gearshift import GearShift
from ..model.kernel import row_is_finite
from ..model.layout import IN_OVERALL_RATIO, pack_parameters
from ..model.nested_springs import CoilLayout
from ..model.parameters import ParameterError, Parameters
from ..inputs.profiles import ProfileError
from ..inputs.scenarios import Scenario, named, step_at
from ..model.simulation import DivergenceError, Simulation
from ..model.stages import published_bodies


def steps_per_tick(params: Parameters) -> int:
    """Integrator steps per publish tick; ParameterError unless 1/publish_rate_hz is a whole number of steps."""
    tick = 1.0 / params["publish_rate_hz"]
    steps = tick / params["integrator.time_step_s"]
    if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
        raise ParameterError(
            f"{params.source}: 1 / 'publish_rate_hz' ({tick:g} s) must be a whole number of "
            f"'integrator.time_step_s' ({params['integrator.time_step_s']:g} s)")
    return int(round(steps))


def built_in_scenario(params: Parameters) -> Scenario | None:
    """The ``scenario`` parameter: none, paper_step, tip_in_tip_out, hysteresis or profile
    (``profile.path``; ParameterError naming the file, line and column if it is bad)."""
    if params["scenario"] == "none":
        return None
    try:
        return named(params, params["scenario"], profile=params["profile.path"])
    except ProfileError as exc:
        raise ParameterError(f"{params.source}: 'profile.path': {exc}") from None


@dataclass(frozen=True)
class TickInputs:
    """What the simulation is given for one tick (after the input gate, before the gear shift)."""

    engine_torque_nm: float
    resistance_torque_nm: float
    gear_request: int | None  # None: no gear requested yet
    clutch_engagement: float | None = None  # 0 open ... 1 closed; None: none commanded (the scenario's, or closed)
    pedal: float | None = None  # 0 ... 1 of full load, instead of the torque (the FMU's input); None: the torque


class LiveRun:
    """Simulation + gear shift + scenario, advanced a tick at a time; outputs after each tick."""

    def __init__(self, params: Parameters, scenario: Scenario | None = None):
        """``scenario``: run this one instead of the parameter ``scenario``'s."""
        self.params = params
        self._scenario = scenario
        self.steps_per_tick = steps_per_tick(params)
        self.tick_s = 1.0 / params["publish_rate_hz"]
        self.time_step_ns = int(round(params["integrator.time_step_s"] * 1e9))
        self.divergences = 0
        # substeps the error control took in the last tick and the most in any tick, with the
        # compute time of each (s)
        self.last_tick_substeps = 0
        self.last_tick_compute_s = 0.0
        self.worst_tick_substeps = 0
        self.worst_tick_substeps_compute_s = 0.0
        self.build()

    def build(self) -> None:
        """Back to the configured initial state."""
        p = self.params
        self.sim = Simulation(p)
        self.scenario = self._scenario if self._scenario is not None else built_in_scenario(p)
        if self.scenario is not None:
            self.sim.start(self.scenario)  # as the offline run starts it (a bench keeps its harmonics)
        else:
            self.sim.set_rolling(p["paper_step.initial_vehicle_speed_m_per_s"], p["paper_step.gear"])
        self.buffer = self.sim.record_buffers(1)
        self.body_names, order = published_bodies(self.sim.driveline)
        self.coil_names = CoilLayout.of(p).names  # the element states' joints, both chains
        self._order = np.array(order)
        self._body = np.array(self.sim.body_indices)[self._order]
        self._body_q, self._body_v, self._effort, self._effort_all = (np.zeros(self._body.size) for _ in range(4))
        self.sim.advance(0, self.buffer, record_every=0, record_last=True)  # the initial outputs
        self.shift = GearShift(self.sim, self.tick_s, shift_time_s=p["shift_time_s"])
        self.engine = engine_for(p, self.scenario)
        self.full_load = FullLoad.of(p)  # a pedal's demand without the engine model
        self._applied_torque = 0.0
        self.clutch = clutch_for(self.sim, self.scenario)
        if self.clutch is not None:  # the initial outputs with the crank's own speed
            self.buffer.rows = 0
            self.clutch.tick(0.0, self.clutch.engagement, 0, self.buffer, 0, record_last=True)

    def apply_parameters(self, params: Parameters) -> None:
        """New values that keep the state layout (the node refuses the others), from the next tick."""
        self.params = params
        self.sim.params = params
        self.full_load = FullLoad.of(params)
        pulsing = self.scenario is not None and self.scenario.pulsation and not params["engine.pulsation"]
        self.sim.packed[:] = pack_parameters(params.with_overrides({"engine.pulsation": True}) if pulsing else params)
        if self.clutch is not None:
            self.clutch.reload(self.sim.packed)

    # --- inputs --------------------------------------------------------------------------------
    def scenario_inputs(self) -> TickInputs:
        if self.scenario is not None and self.scenario.profile is not None:
            profile = self.scenario.profile
            torque, resistance = profile.over(self.sim.time_s, self.tick_s)
            return TickInputs(torque, resistance, profile.gear_at(self.sim.time_s))
        step = step_at(self.scenario.steps, self.sim.time_s) if self.scenario is not None else None
        return TickInputs(0.0, 0.0, None) if step is None else TickInputs(step.engine_torque_nm, 0.0, step.gear)

    @property
    def scenario_done(self) -> bool:
        return self.scenario is not None and self.sim.time_s >= self.scenario.duration_s - 1e-9

    # --- stepping ------------------------------------------------------------------------------
    def tick(self, inputs: TickInputs) -> str | None:
        """Advance one tick.  Returns None, or why the run was reset (divergence, non-finite output)."""
        sim = self.sim
        gear = inputs.gear_request
        if gear is not None and gear != (self.shift.target if self.shift.shifting else sim.gear):
            self.shift.request(gear)  # torque cut, synchroniser, re-engagement: no jump
        torque = self.shift.engine_torque(inputs.engine_torque_nm)
        clutch, scenario = self.clutch, self.scenario
        pedal = inputs.pedal if inputs.pedal is not None else scenario.pedal_at(sim.time_s) if scenario is not None else None
        crank = clutch.engine_speed if clutch is not None else float(sim.v[0])
        if self.engine is not None:  # the engine's own torque for the demand (model/engine.py)
            torque = engine_tick(self.engine, scenario, sim, torque, self.tick_s, crank, pedal)
        elif pedal is not None:  # a torque source: the pedal's share of full load
            torque = self.shift.engine_torque(self.full_load.demand(pedal, crank))
        sim.extra_resistance_nm = inputs.resistance_torque_nm
        self._applied_torque = torque
        buf = self.buffer
        buf.rows = 0
        substeps_before = sim.substeps
        start = time.perf_counter()
        try:
            if clutch is not None:
                engagement = inputs.clutch_engagement
                if engagement is None:
                    engagement = scenario.engagement_at(sim.time_s) if scenario is not None else 1.0
                clutch.tick(torque, engagement, self.steps_per_tick, buf, 0, record_last=True)
            else:
                sim.engine_torque_nm = torque
                sim.advance(self.steps_per_tick, buf, record_every=0, record_last=True)  # the end state only
        except DivergenceError as exc:
            return self._reset(f"{exc}")
        # what the error control spent on this tick (the node compares it with the tick's budget)
        self.last_tick_compute_s = time.perf_counter() - start
        self.last_tick_substeps = sim.substeps - substeps_before
        if self.last_tick_substeps > self.worst_tick_substeps:
            self.worst_tick_substeps = self.last_tick_substeps
            self.worst_tick_substeps_compute_s = self.last_tick_compute_s
        # never publish a non-finite number: one sum is non-finite if any term is
        if not row_is_finite(buf.q, buf.v, buf.normal, buf.torque, 0):
            return self._reset(f"non-finite output near t = {sim.time_s:.6f} s")
        return None

    def _reset(self, why: str) -> str:
        self.divergences += 1
        self.build()
        return why

    # --- outputs (after the last tick) ---------------------------------------------------------
    @property
    def time_ns(self) -> int:
        return self.sim.step_count * self.time_step_ns

    @property
    def damper_torque_pump_side_nm(self) -> float:
        return float(self.buffer.torque[0, 0])

    @property
    def damper_torque_turbine_side_nm(self) -> float:
        return float(self.buffer.torque[0, 1])

    @property
    def overall_ratio(self) -> float:
        """G of the gear engaged now (0 in neutral and while a shift synchronises)."""
        return float(self.sim.inputs[IN_OVERALL_RATIO])

    @property
    def applied_engine_torque_nm(self) -> float:
        """The engine's torque of the last tick (firing harmonics apart; slipping, not the clutch's)."""
        return float(self._applied_torque)

    def element_states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x_i [m], x_i' [m/s], N_i [N] for every coil of ``coil_names`` (views into the tick's buffer)."""
        J = self.sim.elements
        b = self.buffer
        return b.q[0, 1:J + 1], b.v[0, 1:J + 1], b.normal[0]

    def body_states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The bodies in ``body_names`` order (simulation.published_bodies: engine, turbine,
        gearbox, wheel_left, wheel_right, vehicle, then any other): angle [rad], speed [rad/s],
        effort = the torque driving that inertia from the engine side [N*m]:
        T_e (with the firing harmonics when engine.pulsation is on), T_turbine side of the damper,
        T_ts (input shaft), T_lds, T_rds, T_tl + T_tr; a disc after a clutch: the clutch's torque."""
        every = self._effort_all  # reused: 1 kHz callers copy what they keep (the encoders do)
        self.sim.body_efforts(every)
        every[0], every[1] = self.buffer.torque[0, 2], self.buffer.torque[0, 1]  # T_e with its harmonics, if on
        if self.sim.driveline.clutch_after_damper:
            every[2] = self.buffer.clutch[0, 3]
        effort = np.take(every, self._order, out=self._effort)
        np.take(self.buffer.q[0], self._body, out=self._body_q)
        np.take(self.buffer.v[0], self._body, out=self._body_v)
        if self.clutch is not None:  # the engine is the crank, ahead of the disc by the slip
            self._body_q[0], self._body_v[0] = self.buffer.clutch[0, 0], self.buffer.clutch[0, 1]
        return self._body_q, self._body_v, effort

    def clutch_state(self) -> tuple[float, float, float] | None:
        """The clutch now: slip angle taken up [rad], slip speed [rad/s], torque [N*m]; None without one."""
        if self.clutch is None:
            return None
        return self.clutch.slip_angle, float(self.buffer.clutch[0, 2]), float(self.buffer.clutch[0, 3])
