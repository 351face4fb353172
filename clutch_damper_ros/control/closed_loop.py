"""The closed loop in one process (no DDS): plant and controller exchanging exactly what the
lockstep node and the controller node exchange, in the same order.

The node in lockstep publishes the state at t = 0, then waits; each command releases one period
of ``period_ticks`` ticks with that command held; the controller answers the state at the end of
each period.  This loop does the same, so the DDS loop must equal it bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..runs.live import LiveRun, TickInputs
from ..model.parameters import Parameters
from .controllers import DrivelineController


@dataclass
class LoopRun:
    """Every tick's outputs (row 0 = the initial state at t = 0)."""

    time_ns: np.ndarray
    damper_torque_pump_side_nm: np.ndarray
    damper_torque_turbine_side_nm: np.ndarray
    applied_engine_torque_nm: np.ndarray
    speeds_rad_per_s: np.ndarray  # (n, 6): engine, turbine, gearbox, wheel_left, wheel_right, vehicle

    @property
    def time_s(self) -> np.ndarray:
        return self.time_ns * 1e-9


def run_closed_loop(plant: Parameters, controller: DrivelineController, period_ticks: int,
                    duration_s: float, on_tick=None) -> LoopRun:
    """``duration_s`` of the loop from the initial state; the open loop is the ``open_loop``
    controller.  ``on_tick(live)`` sees every tick (the initial state too)."""
    if plant["scenario"] != "none":
        plant = plant.with_overrides({"scenario": "none"})
    live = LiveRun(plant)
    ticks = int(round(duration_s * plant["publish_rate_hz"]))
    n = ticks + 1
    out = LoopRun(np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((n, 6)))

    def keep(row: int) -> None:
        out.time_ns[row] = live.time_ns
        out.damper_torque_pump_side_nm[row] = live.damper_torque_pump_side_nm
        out.damper_torque_turbine_side_nm[row] = live.damper_torque_turbine_side_nm
        out.applied_engine_torque_nm[row] = live.applied_engine_torque_nm
        out.speeds_rad_per_s[row] = live.body_states()[1][:6]  # the default's six (published_bodies)
        if on_tick is not None:
            on_tick(live)

    keep(0)
    row = 0
    while row < ticks:
        _, speeds, efforts = live.body_states()
        command = controller.step(live.time_ns, speeds, float(efforts[0]))
        inputs = TickInputs(command.engine_torque_nm, 0.0, command.gear)
        for _ in range(min(period_ticks, ticks - row)):
            trouble = live.tick(inputs)
            if trouble is not None:
                raise RuntimeError(trouble)
            row += 1
            keep(row)
    return out


def tip_in_metrics(run: LoopRun, step_time_s: float, demand_nm: float, settle_from_s: float = 0.3) -> dict[str, float]:
    """Peak damper torque, its overshoot over the demand, time from the step to 90 % of the demand,
    and the residual oscillation (peak-to-peak of the damper torque from ``settle_from_s`` on)."""
    t = run.time_s
    torque = run.damper_torque_pump_side_nm
    after = t >= step_time_s
    reached = np.nonzero(after & (torque >= 0.9 * demand_nm))[0]
    late = t >= settle_from_s
    return {
        "peak_damper_torque_nm": float(torque.max()),
        "peak_time_s": float(t[int(np.argmax(torque))]),
        "overshoot_over_demand_percent": float(100.0 * (torque.max() / demand_nm - 1.0)),
        "time_to_90_percent_s": float(t[reached[0]] - step_time_s) if reached.size else math.inf,
        "residual_peak_to_peak_nm": float(np.ptp(torque[late])) if late.any() else math.nan,
        "final_damper_torque_nm": float(torque[-1]),
    }
