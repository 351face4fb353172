"""A gear shift without numerical jumps: torque cut, synchroniser, re-engagement.

Simplified from how a synchronised manual gearbox shifts (doc/node.md, "Gear shifts"):

1. unload: the engine torque is cut and the driveline swings back (its shuffle mode); the old
   gear stays engaged until the drive-shaft torque crosses zero or falls below
   ``unload_torque_nm`` (or ``unload_timeout_s`` has passed), so opening it is no jump; what
   spring energy the shafts still hold is booked as ``shift_release_j``;
2. synchronise: neutral (G = 0); a synchroniser cone brakes or drives the gearbox towards the
   new gear's speed, T_sync = -T_max tanh((w_g - G_new w_wheels) / w_s) on the gearbox and
   -G_new T_sync / 2 on each wheel (its reaction through output shaft and differential); it
   only dissipates;
3. engage after at least ``shift_time_s`` once the speeds match within ``match_rad_per_s``;
   `Simulation.set_gear` keeps the drive-shaft wind-up continuous, and with matched speeds the
   shaft damping sees no step either; the engine torque then ramps back over ``ramp_s``.

The synchroniser torque is held over a call of ``tick_s``: w_s must keep T_max tick / (w_s I_g)
below 1 (checked).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .layout import IN_GEARBOX_TORQUE, IN_WHEEL_TORQUE
from .simulation import Simulation


@dataclass
class GearShift:
    sim: Simulation
    tick_s: float
    shift_time_s: float = 0.3
    synchroniser_torque_nm: float = 60.0
    sync_speed_rad_per_s: float = 5.0
    match_rad_per_s: float = 0.05
    unload_torque_nm: float = 2.0
    unload_timeout_s: float = 0.5
    ramp_s: float = 0.1
    target: int | None = None
    phase: str = "engaged"  # engaged | unload | synchronise | ramp
    started_s: float = 0.0
    engaged_s: float = 0.0
    _last_shaft_torque: float = 0.0

    def __post_init__(self) -> None:
        inertia = self.sim.driveline.bodies[self.sim.driveline.gearbox].inertia_kg_m2
        gain = self.synchroniser_torque_nm * self.tick_s / (self.sync_speed_rad_per_s * inertia)
        if gain >= 1.0:
            raise ValueError(f"synchroniser too stiff for a {self.tick_s:g} s tick (gain {gain:.2f} >= 1)")

    @property
    def shifting(self) -> bool:
        return self.target is not None

    def request(self, gear: int) -> None:
        """Start a shift to ``gear`` (ValueError if unknown); a shift in progress is retargeted."""
        self.sim.params.overall_ratio(gear)
        if gear == self.sim.gear and not self.shifting:
            return
        if not self.shifting:
            self.phase = "unload"
            self.started_s = self.sim.time_s
            self._last_shaft_torque = self._drive_shaft_torque()
        self.target = gear

    def mismatch(self) -> float:
        """w_g - G_new w_wheels, rad/s at the gearbox (0 when the target is neutral)."""
        ratio = self.sim.params.overall_ratio(self.target)
        return self.sim.v[self.sim.gearbox_index] - ratio * self.sim.wheels_mean() if ratio != 0.0 else 0.0

    def _drive_shaft_torque(self) -> float:
        return self.sim.drive_shaft_torque()

    def engine_torque(self, commanded_nm: float) -> float:
        """Set the synchroniser inputs for the next tick; returns the engine torque to apply."""
        inputs = self.sim.inputs
        inputs[IN_GEARBOX_TORQUE] = inputs[IN_WHEEL_TORQUE] = 0.0
        now = self.sim.time_s
        if self.phase == "unload":
            shaft = self._drive_shaft_torque()
            crossed = shaft * self._last_shaft_torque <= 0.0
            self._last_shaft_torque = shaft
            if crossed or abs(shaft) < self.unload_torque_nm or now - self.started_s >= self.unload_timeout_s:
                self.sim.set_gear(0)
                self.phase = "synchronise"
            return 0.0
        if self.phase == "synchronise":
            slip = self.mismatch()
            if now - self.started_s >= self.shift_time_s and abs(slip) <= self.match_rad_per_s:
                self.sim.set_gear(self.target)
                self.target = None
                self.phase = "ramp"
                self.engaged_s = now
                return 0.0
            ratio = self.sim.params.overall_ratio(self.target)
            sync = -self.synchroniser_torque_nm * math.tanh(slip / self.sync_speed_rad_per_s) if ratio != 0.0 else 0.0
            inputs[IN_GEARBOX_TORQUE] = sync
            inputs[IN_WHEEL_TORQUE] = -ratio * sync / len(self.sim.wheel_indices)  # on each wheel
            return 0.0
        if self.phase == "ramp":
            fraction = (now - self.engaged_s) / self.ramp_s
            if fraction < 1.0:
                return commanded_nm * fraction
            self.phase = "engaged"
        return commanded_nm
