"""The friction clutch between the flywheel and the clutch disc (no ROS import; doc/model.md s8).

The kernel's pump (layout.py, index 0) is the damper's input: the stages before the damper
(model/stages.py).  With the clutch locked they are one inertia, as in the paper, and the kernel
runs as it always did.  Slipping, the engine side J_e (the stages before the clutch) turns on
its own and the pump is the disc alone, J_d (the stages between the clutch and the damper):

    J_e w_e' = T_e - T_c,      the disc (the pump) driven by T_c,

with T_c = d T_cap(e, |s|), d the slip's sign (s = w_e - w_d), held over a grid step like every
other input; the engine side's step is then exact.  The capacity (INSTALLATIONS.md; Modelica's
``Rotational.Components.Clutch``) is

    T_cap = mu_c(|s|) F(e) r_eff z,    locked: peak mu_c(0) F(e) r_eff z,

mu_c a table against the slip speed, F the clamp load against the engagement e (0 open ... 1
closed), r_eff the friction radius, z the faces.

* **Unlock**: the torque that keeps the clutch locked, T_lock = J_d/J T_e + J_e/J T_pump (the
  disc's share of the engine torque and the damper's reaction, J = J_e + J_d), is checked at
  every grid point (the kernel, P_CLUTCH_CAPACITY) and at the start of every tick; above the
  static capacity the clutch slips from that point, in T_lock's direction.
* **Lock**: where a slipping step takes the slip through 0 (or within
  ``clutch.lock_tolerance_rad_per_s`` of it), the step is taken again to the crossing, located
  on the slip's line over the step, the two sides are joined there with their momentum
  (the speed difference left is of the order of the tolerance; its energy is heat), and the
  rest of the step is taken locked.  Lock and unlock are counted and timed.
* **Heat**: T_c (dtheta_e - dtheta_d) each slipping step, exact for the held torque, in the
  ledger as ``clutch_heat_j``; the engine's work (T_e dtheta_e) is the input work, and the
  engine side's kinetic energy is in the kinetic energy while it turns on its own.

The crank angle is the pump's plus the slip angle taken up so far; the firing harmonics
(engine.orders) act on the crank: on the engine side while slipping, through the pump's phase
while locked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .kernel.workspace import EV_T_PUMP
from .layout import (L_INPUT_WORK, L_KINETIC, P_CLUTCH_CAPACITY, P_CLUTCH_DISC_SHARE, P_I_PUMP, P_PULSE_COUNT,
                     P_PULSE_ORDER, P_PULSE_PHASE)
from .parameters import Parameters
from .powertrain import engine_pulsation_torque


@dataclass(frozen=True)
class ClutchCharacteristic:
    """Capacity from engagement and slip speed (doc/model.md s8)."""

    engagement: np.ndarray  # 0 ... 1, increasing
    clamp_load_n: np.ndarray
    slip_speed_rad_per_s: np.ndarray  # increasing, from 0
    friction_coefficient: np.ndarray
    static_peak: float  # mu_static / mu_c(0), >= 1
    effective_radius_m: float
    faces: int

    @classmethod
    def of(cls, params: Parameters) -> "ClutchCharacteristic":
        v = params.values
        return cls(np.asarray(v["clutch.engagement"], float), np.asarray(v["clutch.clamp_load_n"], float),
                   np.asarray(v["clutch.slip_speed_rad_per_s"], float),
                   np.asarray(v["clutch.friction_coefficient"], float), float(v["clutch.static_peak"]),
                   float(v["clutch.effective_radius_m"]), int(v["clutch.faces"]))

    def clamp_load(self, engagement: float) -> float:
        return float(np.interp(engagement, self.engagement, self.clamp_load_n))

    def sliding(self, engagement: float, slip_speed: float) -> float:
        """mu_c(|s|) F(e) r_eff z, N*m."""
        mu = float(np.interp(abs(slip_speed), self.slip_speed_rad_per_s, self.friction_coefficient))
        return mu * self.clamp_load(engagement) * self.effective_radius_m * self.faces

    def static(self, engagement: float) -> float:
        """What the locked clutch holds at most: peak mu_c(0) F(e) r_eff z, N*m."""
        return self.static_peak * self.sliding(engagement, 0.0)


@dataclass
class ClutchLog:
    """Lock and unlock instants [s] (a lock's located within its step)."""

    locks: list[float] = field(default_factory=list)
    unlocks: list[float] = field(default_factory=list)


class Clutch:
    """The clutch of one Simulation; :meth:`tick` advances it a tick with the clutch's engagement."""

    def __init__(self, sim, engagement: float = 1.0):
        self.sim = sim
        self.locked = True
        self.engagement = engagement
        self.w_e = float(sim.v[0])
        self.direction = 1.0
        self.torque_nm = 0.0  # T_c of the last step (locked: T_lock)
        self.previous_slip = None  # s at the start of the last slipping step (friction_step: midpoint)
        self.log = ClutchLog()
        self.reload(sim.packed)

    # --- the state as the outputs see it ---------------------------------------------------
    @property
    def slip_angle(self) -> float:
        """theta_e - theta_p taken up so far, rad (kept by the Simulation, which records it)."""
        return self.sim.crank_lead_rad

    @slip_angle.setter
    def slip_angle(self, value: float) -> None:
        self.sim.crank_lead_rad = value

    @property
    def heat_j(self) -> float:
        return self.sim.clutch_heat_j

    @heat_j.setter
    def heat_j(self, value: float) -> None:
        self.sim.clutch_heat_j = value

    @property
    def engine_speed(self) -> float:
        return float(self.sim.v[0]) if self.locked else self.w_e

    @property
    def engine_angle(self) -> float:
        return float(self.sim.q[0]) + self.slip_angle

    @property
    def slip_speed(self) -> float:
        return 0.0 if self.locked else self.w_e - float(self.sim.v[0])

    def lock_torque(self, engine_torque: float) -> float:
        """T_lock: what keeps the clutch locked now, with the engine torque (firing harmonics
        included) and the damper's reaction at the present state."""
        share = self.locked_packed[P_CLUTCH_DISC_SHARE]
        return share * engine_torque + (1.0 - share) * float(self.sim.workspace[5][EV_T_PUMP])

    def reload(self, packed: np.ndarray) -> None:
        """The parameters (``packed`` from ``sim.params``; at the start, or the node's new values
        that keep the layout) from the next step."""
        params = self.sim.params
        self.curve = ClutchCharacteristic.of(params)
        self.disc = params.driveline.disc_inertia_kg_m2
        self.engine_side = params.driveline.engine_side_inertia_kg_m2
        self.tolerance = float(params["clutch.lock_tolerance_rad_per_s"])
        self.midpoint = params["integrator.friction_step"] == "midpoint"
        self.crank_packed = packed.copy()  # the firing harmonics' phases at the crank angle
        self.locked_packed = packed.copy()
        self.slipping_packed = packed.copy()
        self.slipping_packed[P_I_PUMP] = self.disc
        self.slipping_packed[P_PULSE_COUNT] = 0.0  # the harmonics act on the engine side (here)
        self.slipping_packed[P_CLUTCH_CAPACITY] = 0.0
        self._apply_mode()

    # --- modes ------------------------------------------------------------------------------
    def _apply_mode(self) -> None:
        if self.locked:
            self._use_locked()
        else:
            self.sim.packed[:] = self.slipping_packed

    def _use_locked(self) -> None:
        p = self.locked_packed
        self.static_capacity = self.curve.static(self.engagement)
        p[P_CLUTCH_CAPACITY] = max(self.static_capacity, 1e-300)  # > 0: checked
        self._crank_phases(p)
        self.sim.packed[:] = p
        self.sim.forget_history()

    def _crank_phases(self, p: np.ndarray) -> None:
        """The firing harmonics' phases while locked: the crank leads the pump by the slip angle."""
        for k in range(int(p[P_PULSE_COUNT])):
            p[P_PULSE_PHASE + k] = self.crank_packed[P_PULSE_PHASE + k] + p[P_PULSE_ORDER + k] * self.slip_angle

    def slip_from(self, engine_speed: float) -> None:
        """Slipping from now, the engine side at ``engine_speed`` (a launch's start)."""
        self._unlock(1.0 if engine_speed >= float(self.sim.v[0]) else -1.0, record=False)
        self.w_e = engine_speed

    def _unlock(self, direction: float, record: bool = True) -> None:
        self.locked = False
        self.previous_slip = None
        self.w_e = float(self.sim.v[0])
        self.direction = direction
        self.sim.packed[:] = self.slipping_packed
        self.sim.forget_history()
        if record:
            self.log.unlocks.append(self.sim.time_s)

    def _crank_pulse(self, h: float) -> float:
        """The firing harmonics over a step of h at the crank's angle and speed (powertrain.py)."""
        p = self.crank_packed
        if p[P_PULSE_COUNT] == 0.0:
            return 0.0
        return float(engine_pulsation_torque(self.engine_angle, self.engine_speed, h, p))

    # --- stepping ---------------------------------------------------------------------------
    def tick(self, engine_torque: float, engagement: float, n_steps: int, buf, every: int, record_last: bool) -> None:
        """``n_steps`` grid steps with the engine's net torque (firing harmonics not included)
        and the engagement held; rows into ``buf`` as Simulation.advance records them."""
        sim = self.sim
        if engagement != self.engagement:
            self.engagement = engagement
            if self.locked:
                self._use_locked()
        if n_steps == 0:  # the present state's row only
            if record_last:
                rows0 = buf.rows
                sim.advance(0, buf, every, record_last=True)
                if self.locked:
                    self._fill_locked(buf, rows0)
                elif buf.rows > rows0:
                    self._fill_slipping_row(buf, buf.rows - 1, engine_torque)
            return
        done = 0
        while done < n_steps:
            last = record_last and done == n_steps - 1
            if self.locked:
                t_lock = self.lock_torque(self._engine_torque_over(sim.time_step_s, engine_torque))
                if abs(t_lock) > self.static_capacity:
                    self._unlock(math.copysign(1.0, t_lock))
                    continue
                sim.engine_torque_nm = engine_torque
                rows0 = buf.rows
                sim.advance(n_steps - done, buf, every, record_last=record_last)  # stops where it cannot hold
                self._fill_locked(buf, rows0)
                done += sim.last_steps
            else:
                self._slip_step(engine_torque, buf, every, last)
                done += 1

    def _fill_locked(self, buf, rows0: int) -> None:
        """After a locked call: Simulation.advance filled its rows' clutch columns."""
        if buf.rows > rows0:
            self.torque_nm = float(buf.clutch[buf.rows - 1, 3])

    def _fill_slipping_row(self, buf, row: int, engine_torque: float) -> None:
        """The clutch columns of the present state's row, slipping."""
        buf.clutch[row] = (self.engine_angle, self.w_e, self.slip_speed, self.torque_nm, 0.0, self.heat_j)
        buf.torque[row, 2] = engine_torque
        buf.ledger[row, L_KINETIC] += 0.5 * self.engine_side * self.w_e * self.w_e

    def _engine_torque_over(self, h: float, engine_torque: float) -> float:
        """The engine's torque over a step of h: the firing harmonics at the crank added."""
        return engine_torque + self._crank_pulse(h)

    def _slip_now(self) -> float:
        """The slip speed s of the present state, rad/s."""
        return self.w_e - float(self.sim.v[0])

    def _own_state(self):
        """What the clutch keeps beside the Simulation's state (the engine side's speed)."""
        return self.w_e

    def _set_own_state(self, kept) -> None:
        self.w_e = kept

    def _join(self) -> None:
        """Join the two sides with their momentum; the speed left between them is heat."""
        sim = self.sim
        w_d = float(sim.v[0])
        joined = (self.engine_side * self.w_e + self.disc * w_d) / (self.engine_side + self.disc)
        self.heat_j += 0.5 * self.engine_side * self.disc / (self.engine_side + self.disc) * (self.w_e - w_d) ** 2
        sim.v[0] = joined

    def _slip_step(self, engine_torque: float, buf, every: int, record_last: bool) -> None:
        """One grid step slipping; if the slip reaches 0 in it, slipping to there, locked after."""
        sim = self.sim
        h = sim.time_step_s
        s0 = self._slip_now()
        if abs(s0) > self.tolerance:
            self.direction = math.copysign(1.0, s0)
        capacity = self.curve.sliding(self.engagement, self._capacity_slip(s0))
        self.previous_slip = s0
        t_c = self.direction * capacity
        t_engine = self._engine_torque_over(h, engine_torque)
        snapshot = sim.snapshot(buf) if capacity > 0.0 else None  # open, it cannot lock in this step
        kept = self._own_state()
        self._slip_part(t_c, t_engine, h, buf, every, record_last)
        s1 = self._slip_now()
        crossed = capacity > 0.0 and (self.direction * s1 <= self.tolerance)
        if not crossed:
            sim.step_count += 1
            sim.time_s = sim.step_count * h
            return
        # the slip reached 0 in this step: again, to the crossing, then locked for the rest
        fraction = min(1.0, max(0.0, s0 / (s0 - s1))) if s0 != s1 else 1.0
        sim.restore(snapshot, buf)  # the slip angle and the heat with it
        self._set_own_state(kept)
        h1 = fraction * h
        if h1 > 0.0:
            self._slip_part(t_c, t_engine, h1, buf, every, record_last and fraction == 1.0)
        self._join()
        self.locked = True
        self.log.locks.append(sim.step_count * h + h1)
        self._use_locked()
        h2 = h - h1
        if h2 > 0.0:
            sim.engine_torque_nm = engine_torque
            rows0 = buf.rows
            sim.advance_part(h2, buf, record=False, record_last=record_last, t_start=sim.step_count * h + h1)
            self._fill_locked(buf, rows0)
        sim.step_count += 1
        sim.time_s = sim.step_count * h

    def _capacity_slip(self, s0: float) -> float:
        """The slip speed mu_c is taken at over a slipping step: s0 at its start (friction_step:
        end: first order in the grid step where mu_c rises with slip), or its mean over the step
        (midpoint, as the coils' friction.midpoint_sliding_terms): the end extrapolated from the
        last step's change, 2 s0 - s_prev, averaged with s0; where that end is past 0 the clutch
        locks inside the step and the slipping part's mean is s0 / 2.  The first step after an
        unlock has no history and takes s0."""
        if not self.midpoint or self.previous_slip is None:
            return s0
        end = 2.0 * s0 - self.previous_slip
        return 0.5 * s0 if end * s0 < 0.0 else 0.5 * (s0 + end)

    def _slip_part(self, t_c: float, t_engine: float, h: float, buf, every: int, record_last: bool) -> None:
        """The kernel's step of h with T_c on the disc; the engine side's exact step beside it."""
        sim = self.sim
        accel = (t_engine - t_c) / self.engine_side
        theta_d0 = float(sim.q[0])
        th_e0, w_e0 = self.engine_angle, self.w_e
        sim.engine_torque_nm = t_c
        rows0 = buf.rows
        record = every > 0 and sim.step_count % every == 0  # the grid step's start row
        sim.advance_part(h, buf, record=record, record_last=record_last, t_start=sim.step_count * sim.time_step_s)
        w_e1 = w_e0 + h * accel
        dth_e = 0.5 * h * (w_e0 + w_e1)
        dth_d = float(sim.q[0]) - theta_d0
        self.w_e = w_e1
        self.slip_angle = th_e0 + dth_e - float(sim.q[0])
        self.torque_nm = t_c
        sim.ledger[L_INPUT_WORK] += t_engine * dth_e - t_c * dth_d  # the kernel booked T_c dtheta_d
        heat_before = self.heat_j
        self.heat_j += t_c * (dth_e - dth_d)
        for row in range(rows0, buf.rows):  # the step's start row, and its end if record_last
            start = row == rows0 and record
            w_row, th_row = (w_e0, th_e0) if start else (w_e1, th_e0 + dth_e)
            buf.clutch[row] = (th_row, w_row, w_row - buf.v[row, 0], t_c, 0.0, heat_before if start else self.heat_j)
            buf.torque[row, 2] = t_engine
            buf.ledger[row, L_KINETIC] += 0.5 * self.engine_side * w_row * w_row
            if not start:
                buf.ledger[row, L_INPUT_WORK] += t_engine * dth_e - t_c * dth_d


def clutch_for(sim, scenario) -> Clutch | None:
    """The clutch of a run with ``scenario`` (None: the node on its commands), or None without
    one (no clutch stage in ``driveline.stages``, or on the bench): before the damper this
    module's, after it model/block_clutch.py's.  It starts locked unless the scenario's engine
    turns at another speed than the disc (a launch from standstill: open, slipping)."""
    if sim.driveline.clutch is None or (scenario is not None and scenario.bench is not None):
        return None
    engagement = scenario.engagement_at(0.0) if scenario is not None else 1.0
    if sim.driveline.clutch_after_damper:
        from .block_clutch import BlockClutch  # it builds on this module's Clutch
        clutch = BlockClutch(sim, engagement=engagement)
    else:
        clutch = Clutch(sim, engagement=engagement)
    w_engine = scenario.initial_engine_speed_rad_per_s if scenario is not None else None
    if w_engine is not None and w_engine != float(sim.v[0]):
        clutch.slip_from(w_engine)
    return clutch
