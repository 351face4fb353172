"""The designed controller's figures in doc/closed-loop.md, from the current default.

    .venv/bin/python doc/scripts/measure_design.py

Runs `clutch-damper design-controller` for gears 1-5 at a 1 ms period into a temporary folder
and prints its report.md (poles, margins, the tip-in per gear: linear prediction, designed and
anti-jerk on the nonlinear plant), then the tip-in with the 3 -> 4 shift: the largest tick-to-
tick step of the damper torque from the shift request on, and the last 0.2 s's peak to peak.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from clutch_damper_ros.control import DrivelineController, demand_profile, run_closed_loop
from clutch_damper_ros.control.design_report import write_design
from clutch_damper_ros.model import load_parameters


def main() -> int:
    plant = load_parameters()
    with tempfile.TemporaryDirectory() as tmp:
        write_design(plant, [1, 2, 3, 4, 5], 1, Path(tmp), figure=False)
        print((Path(tmp) / "report.md").read_text())
        from clutch_damper_ros.control.design import load_schedule

        schedule = load_schedule(Path(tmp) / "schedule.json")
    profile = demand_profile(plant, "tip_in_shift")
    print("| law | largest torque step from 0.4 s | peak from 0.4 s | p-p over the last 0.2 s | engine torque |")
    print("|---|---|---|---|---|")
    for law in ("open_loop", "anti_jerk", "designed"):
        run = run_closed_loop(plant, DrivelineController(plant, law, 1e-3, profile=profile, schedule=schedule), 1, 1.6)
        t, torque = run.time_s, run.damper_torque_pump_side_nm
        after = t >= 0.4
        step = np.abs(np.diff(torque))[after[1:]]
        te = run.applied_engine_torque_nm[after]
        print(f"| {law} | {step.max():.2f} N·m at {t[1:][after[1:]][step.argmax()]:.3f} s | {torque[after].max():.2f} N·m | "
              f"{np.ptp(torque[t >= 1.4]):.3f} N·m | {te.min():.1f} … {te.max():.1f} N·m |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
