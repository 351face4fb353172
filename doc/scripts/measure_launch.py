"""The clutch (doc/model.md s8) on the default car: the launch, the stall against the release
time, idle in gear with the clutch open, and the closed form of the engagement.

    .venv/bin/python doc/scripts/measure_launch.py

Prints the figures doc/model.md s8 quotes, from the current default.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from clutch_damper_ros.inputs.scenarios import named
from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.model.simulation import compile_kernel
from clutch_damper_ros.units import rad_per_s_to_rpm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from measure_engine import run  # noqa: E402  (the run at 1 ms rows, and its ScenarioRun)


def main() -> None:
    compile_kernel()
    params = load_parameters()
    engine_max = max(params["engine.full_load_torque_nm"])
    result, launch = run(params, named(params, "launch"))
    started = time.perf_counter()
    run(params, named(params, "launch"))
    wall = time.perf_counter() - started
    start, ramp = params["launch.start_s"], params["launch.clutch_time_s"]
    rpm = rad_per_s_to_rpm(result.crank_speed_rad_per_s)
    t = result.time_s
    bite = start + ramp * params["clutch.engagement"][int(np.argmax(np.asarray(params["clutch.clamp_load_n"]) > 0)) - 1]
    lock = launch.clutch.log.locks[0]
    peak = result.damper_torque_pump_side_nm.max()
    print(f"launch (1st gear, pedal 0 -> {params['launch.pedal']:g} over {params['launch.pedal_time_s']:g} s, clutch "
          f"0 -> 1 over {ramp:g} s from {start:g} s): the clutch bites at {bite:.3f} s and locks at {lock:.3f} s "
          f"(slipping {lock - bite:.3f} s, {len(launch.clutch.log.locks)} lock, {len(launch.clutch.log.unlocks)} "
          f"unlocks); engine from {rpm[0]:.0f} rpm down to {rpm[t > start].min():.0f} rpm at "
          f"{t[t > start][np.argmin(rpm[t > start])]:.3f} s; clutch energy {result.ledger['clutch_heat_j'][-1] / 1e3:.3f} kJ;"
          f" peak damper torque {peak:.1f} N*m = {peak / engine_max:.2f} x the engine's maximum {engine_max:g} N*m; "
          f"energy residual {np.abs(result.energy_residual_j()).max():.2e} J of "
          f"{result.ledger['input_work_j'][-1] / 1e3:.1f} kJ input; real-time factor {t[-1] / wall:.0f}")
    hard = params.with_overrides({"launch.pedal": 0.8, "launch.pedal_time_s": 0.3, "launch.clutch_time_s": 0.8})
    result, launch = run(hard, named(hard, "launch"))
    rpm = rad_per_s_to_rpm(result.crank_speed_rad_per_s)
    peak = result.damper_torque_pump_side_nm.max()
    print(f"hard launch (pedal 0 -> 0.8 over 0.3 s, clutch over 0.8 s): the engine revs to {rpm[result.time_s < launch.clutch.log.locks[0]].max():.0f} rpm, the "
          f"clutch locks at {launch.clutch.log.locks[0]:.3f} s; clutch energy "
          f"{result.ledger['clutch_heat_j'][-1] / 1e3:.3f} kJ; peak damper torque {peak:.1f} N*m = "
          f"{peak / engine_max:.2f} x the engine's maximum, at {t[np.argmax(result.damper_torque_pump_side_nm)]:.3f} s")
    for release in (0.1, 0.2, 0.3, 0.4, 0.6, 1.0, 1.5):
        p = params.with_overrides({"stall.clutch_time_s": release})
        result, stall = run(p, named(p, "stall"))
        rpm = rad_per_s_to_rpm(result.crank_speed_rad_per_s)
        stalls = stall.engine.log.stalls
        print(f"stall scenario, release over {release:g} s, no pedal: "
              + (f"stalls at {stalls[0]:.3f} s" if stalls else f"runs on, lowest {rpm[t[:rpm.size] > 0.2].min():.0f} rpm")
              + f"; clutch energy {result.ledger['clutch_heat_j'][-1] / 1e3:.3f} kJ, lock at "
              + (", ".join(f"{x:.3f}" for x in stall.clutch.log.locks) or "none") + " s")
    result, _ = run(params, named(params, "idle_in_gear"))
    rpm = rad_per_s_to_rpm(result.crank_speed_rad_per_s)
    last = result.time_s >= result.time_s[-1] - 0.6
    print(f"idle in 1st with the clutch open: mean {rpm[last].mean():.1f} rpm, {np.ptp(rpm[last]):.1f} rpm peak to "
          f"peak; disc {rad_per_s_to_rpm(np.abs(result.speeds_rad_per_s[:, 0]).max()):.2g} rpm at most, damper torque "
          f"{np.abs(result.damper_torque_pump_side_nm).max():.2g} N*m at most")


if __name__ == "__main__":
    main()
