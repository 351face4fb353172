"""The table of doc/integrator.md, "Where it does not converge": the drive cycle's coast, where
the consistent chain sits at zero wind-up with its spring held by friction, by stepping.

    .venv/bin/python doc/scripts/measure_coast.py

Each row runs ``drive_cycle_3rd`` to 34 s with the road load of doc/long-runs.md and reports the
pump-side torque over 31-34 s (its mean and standard deviation), the substeps of the whole run,
those kept at zero wind-up over their tolerance (kernel/control.py, KINK_LEVEL) and the wall
time (one run each, a shared 2-core machine).  About a minute.
"""

from __future__ import annotations

import time

from clutch_damper_ros.inputs.scenarios import from_profile
from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.model.simulation import compile_kernel
from clutch_damper_ros.runs import run_scenario

ROAD = {"road.rolling_resistance_coefficient": 0.012, "road.drag_area_m2": 0.65}
WINDOW_S = (31.0, 34.0)


def main() -> int:
    compile_kernel()
    base = load_parameters().with_overrides(ROAD)
    rtol, atol = base["integrator.relative_tolerance"], base["integrator.absolute_tolerance_nm"]
    fixed = {"integrator.error_control": False}
    settings = [
        ("fixed 0.25 ms", {**fixed, "integrator.time_step_s": 2.5e-4}),
        ("fixed 1/32 ms", {**fixed, "integrator.time_step_s": 1e-3 / 32}),
        ("fixed 1/128 ms", {**fixed, "integrator.time_step_s": 1e-3 / 128}),
        ("fixed 1/32 ms, friction_tolerance 1e-6",
         {**fixed, "integrator.time_step_s": 1e-3 / 32, "integrator.friction_tolerance": 1e-6}),
        ("controlled, default", {}),
        ("controlled, 1/10 of the tolerance",
         {"integrator.relative_tolerance": rtol / 10, "integrator.absolute_tolerance_nm": atol / 10}),
        ("controlled, default, relative to the damper torque alone", {"integrator.relative_to": "damper_torque"}),
        ("step doubling, default", {"integrator.error_estimate": "step_doubling"}),
    ]
    print("| stepping | pump-side torque, mean | its standard deviation | substeps for 34 s "
          "| of them kept at zero wind-up | wall |")
    print("|---|---|---|---|---|---|")
    for label, overrides in settings:
        params = base.with_overrides(overrides)
        start = time.perf_counter()
        result = run_scenario(params, from_profile(params, "drive_cycle_3rd", WINDOW_S[1]), record_interval_s=1e-3)
        wall = time.perf_counter() - start
        rows = (result.time_s >= WINDOW_S[0]) & (result.time_s <= WINDOW_S[1])
        torque = result.damper_torque_pump_side_nm[rows]
        stats = result.stats
        counts = [f"{stats[key]:,.0f}".replace(",", " ")
                  for key in ("substeps", "substeps_kept_at_zero_windup_over_tolerance")]
        mean = f"{torque.mean():.2f}".replace("-", "−")
        print(f"| {label} | {mean} N·m | {torque.std():.2f} N·m | {counts[0]} | {counts[1]} | {wall:.2f} s |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
