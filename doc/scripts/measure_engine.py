"""The engine's own torque (doc/model.md s7) on the default driveline, in neutral: the start from
rest, idle with the firing pulses, and the stall without a governor.

    .venv/bin/python doc/scripts/measure_engine.py

Prints the figures doc/model.md s7 quotes, from the current default.
"""

from __future__ import annotations

import numpy as np

from clutch_damper_ros.inputs.scenarios import Scenario, named
from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.model.simulation import Result
from clutch_damper_ros.runs.live import LiveRun, TickInputs
from clutch_damper_ros.runs.runner import ScenarioRun
from clutch_damper_ros.units import rad_per_s_to_rpm, rpm_to_rad_per_s


def run(params, scenario):
    r = ScenarioRun(params, scenario, 1e-3, chunk_s=1.0)
    return Result.concatenate(list(r.chunks())), r


def main() -> None:
    params = load_parameters()
    result, start = run(params, named(params, "engine_start"))
    rpm = rad_per_s_to_rpm(result.speeds_rad_per_s[:, 0])
    t = result.time_s
    key = params["engine_start.key_on_s"]
    reached = t[np.argmax(rpm >= params["engine.idle_speed_rpm"])]
    print(f"engine start (neutral, key at {key:g} s): fires at {start.engine.log.starts[0]:.3f} s, "
          f"{params['engine.idle_speed_rpm']:g} rpm at {reached:.3f} s ({reached - key:.3f} s after the key), "
          f"overshoot to {rpm.max():.0f} rpm ({rpm.max() / params['engine.idle_speed_rpm'] - 1:.1%}), "
          f"{rpm[-1]:.1f} rpm at {t[-1]:g} s; damper torque {result.damper_torque_pump_side_nm.max():.1f} / "
          f"{result.damper_torque_pump_side_nm.min():.1f} N*m")
    result, _ = run(params, named(params, "idle"))
    rpm = rad_per_s_to_rpm(result.speeds_rad_per_s[:, 0])
    last = result.time_s >= result.time_s[-1] - 0.6
    torque = result.damper_torque_pump_side_nm[last]
    print(f"idle (neutral, firing pulses {params['engine.amplitudes_nm'][0]:g} N*m at order "
          f"{params['engine.orders'][0]:g}): mean {rpm[last].mean():.1f} rpm, {np.ptp(rpm[last]):.1f} rpm peak to "
          f"peak; damper torque {np.ptp(torque):.1f} N*m peak to peak")
    calm = params.with_overrides({"engine.governor_kp_nms_per_rad": 0.0, "engine.governor_ki_nm_per_rad": 0.0})
    live = LiveRun(calm, Scenario(name="neutral", duration_s=10.0, initial_gear=0, combustion=True,
                                  initial_engine_speed_rad_per_s=rpm_to_rad_per_s(800.0)))
    for _ in range(3000):
        live.tick(TickInputs(0.0, 0.0, None))
    print(f"governor off at idle: the drag stalls the engine at {live.engine.log.stalls[0]:.3f} s "
          f"(below {calm['engine.stall_speed_rpm']:g} rpm); at 3 s it turns at "
          f"{rad_per_s_to_rpm(live.body_states()[1][0]):.2f} rpm")


if __name__ == "__main__":
    main()
