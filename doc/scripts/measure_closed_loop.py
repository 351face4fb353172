"""The tip-in table of doc/closed-loop.md (and the README's closed-loop row), from the current default.

    .venv/bin/python doc/scripts/measure_closed_loop.py

Each law on the paper's tip-in (0 -> 100 N*m at 0.05 s, 40 km/h, 3rd), in-process loop, 1 ms
ticks, 0.6 s: the same loop the DDS lockstep runs (bit for bit, test/ros/test_closed_loop.py).
The realtime row is `clutch-damper closed-loop --controller anti_jerk --mode realtime`.  The
designed rows design their schedule here, for 3rd at each period (`clutch-damper design-controller`).
"""

from __future__ import annotations

from clutch_damper_ros.control import DrivelineController, run_closed_loop, tip_in_metrics
from clutch_damper_ros.control.design import design_schedule
from clutch_damper_ros.model import load_parameters

ROWS = (("open loop", "open_loop", 1), ("feedback, 1 ms", "feedback", 1),
        ("shaping + feedforward, 1 ms", "shaping", 1), ("**anti_jerk**, 1 ms", "anti_jerk", 1),
        ("anti_jerk, 10 ms", "anti_jerk", 10), ("**designed**, 1 ms", "designed", 1), ("designed, 10 ms", "designed", 10))


def main() -> int:
    plant = load_parameters()
    print("| law, period | peak damper torque | time to 90 % of the demand | residual p-p from 0.3 s | final |")
    print("|---|---|---|---|---|")
    for label, law, period in ROWS:
        schedule = design_schedule(plant, [3], period * 1e-3) if law == "designed" else None
        controller = DrivelineController(plant, law, period * 1e-3, schedule=schedule)
        m = tip_in_metrics(run_closed_loop(plant, controller, period, 0.6), 0.05, 100.0)
        b = "**" if label.startswith("**") else ""  # the chosen law, bold
        print(f"| {label} | {b}{m['peak_damper_torque_nm']:.1f} N·m{b} | {b}{m['time_to_90_percent_s']:.3f} s{b} | "
              f"{b}{m['residual_peak_to_peak_nm']:.2f} N·m{b} | {m['final_damper_torque_nm']:.1f} N·m |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
