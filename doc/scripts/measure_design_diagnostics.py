"""The diagnostic figures of doc/closed-loop.md ("Designed from the plant"): why the linear
prediction settles later than the plant, and what the designed law's gear change was before.

    .venv/bin/python doc/scripts/measure_design_diagnostics.py

1. The tip-in in 3rd with and without coil friction: T_1 6 ms after the step, and how many
   bristles are saturated (z >= 0.99 mu_k / K_s) 5 and 20 ms after it.
2. Each gear designed on the bristles (``limit="sticking"``) and run on the plant: settling
   time (2 % band) and the damper torque at the end.
3. The 3 -> 4 shift: when the designed law asks for the gear and T_1 then; the largest torque
   step with the law's first unwinding (to 0 N*m, no settled criterion); and, with the observer
   predicting from the torque it sent instead of the one applied, the post-shift peak to peak
   and how far the estimate runs from T_1 after the engagement.
"""

from __future__ import annotations

import math

import numpy as np

from clutch_damper_ros.control import DrivelineController, demand_profile, run_closed_loop
from clutch_damper_ros.control import controllers
from clutch_damper_ros.control.design import design_schedule
from clutch_damper_ros.control.design_report import gear_plant, settling_time_s
from clutch_damper_ros.model import load_parameters

FRICTIONLESS = {"friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0}


def stick_front(params, schedule) -> None:
    design = schedule.gears[3]
    plant = gear_plant(params, design)
    step = plant["paper_step.step_time_s"]
    saturated = plant["friction.kinetic_coefficient"] / plant["friction.stiffness_per_m"]
    for label, over in (("with friction", {}), ("without coil friction", FRICTIONLESS)):
        bristles = []
        run = run_closed_loop(plant.with_overrides(over), DrivelineController(plant, "designed", 1e-3,
                                                                              schedule=schedule),
                              1, 0.1, on_tick=lambda live: bristles.append(live.sim.z.copy()))
        at = int(round(step / 1e-3))
        line = f"- 3rd, {label}: T_1 6 ms after the step {run.damper_torque_pump_side_nm[at + 6]:.1f} N·m"
        if saturated > 0.0 and not over:
            counts = [int((bristles[at + ms] >= 0.99 * saturated).sum()) for ms in (5, 20)]
            line += f"; bristles saturated after 5 ms: {counts[0]} of {bristles[0].size}, after 20 ms: {counts[1]}"
        print(line)


def sticking_designs(params) -> None:
    gears = [1, 2, 3, 4, 5]
    schedule = design_schedule(params, gears, 1e-3, limit="sticking")
    for gear in gears:
        design = schedule.gears[gear]
        plant = gear_plant(params, design)
        run = run_closed_loop(plant, DrivelineController(plant, "designed", 1e-3, schedule=schedule), 1, 0.6)
        torque = run.damper_torque_pump_side_nm
        settle = settling_time_s(run.time_s, torque, plant["paper_step.step_time_s"],
                                 plant["paper_step.engine_torque_after_nm"])
        print(f"- designed on the bristles, gear {gear}: settling {settle:.3f} s, T_1 at the end {torque[-1]:.2f} N·m")


def shift_variants(params, schedule) -> None:
    profile = demand_profile(params, "tip_in_shift")

    def run(**changes):
        saved = {name: getattr(controllers, name) for name in ("UNWIND_TARGET_NM", "UNWIND_SETTLED_NM")}
        applied = controllers.DesignedLaw.applied
        try:
            for name, value in changes.items():
                if name == "predict_with_sent":
                    controllers.DesignedLaw.applied = lambda self, torque_nm: None
                else:
                    setattr(controllers, name, value)
            controller = DrivelineController(params, "designed", 1e-3, profile=profile, schedule=schedule)
            phases, estimates = [], []

            def on_tick(live):
                phases.append(live.shift.phase)
                law = controller.observer
                estimates.append(law.damper_torque_estimate_nm() if law is not None and law.corrected is not None
                                 else math.nan)

            loop = run_closed_loop(params, controller, 1, 1.6, on_tick=on_tick)
        finally:
            controllers.DesignedLaw.applied = applied
            for name, value in saved.items():
                setattr(controllers, name, value)
        return loop, np.array(phases), np.array(estimates)

    loop, phases, _ = run()
    t, torque = loop.time_s, loop.damper_torque_pump_side_nm
    asked = int(np.nonzero(phases == "unload")[0][0])
    print(f"- the designed law asks for the gear at {t[asked]:.3f} s, T_1 {torque[asked]:.2f} N·m")
    first, _, _ = run(UNWIND_TARGET_NM=0.0, UNWIND_SETTLED_NM=math.inf)
    steps = np.abs(np.diff(first.damper_torque_pump_side_nm))
    after = first.time_s[1:] >= 0.4
    k = int(np.argmax(np.where(after, steps, 0.0)))
    print(f"- unwound to 0 N·m (no settled criterion): largest step {steps[k]:.2f} N·m at {first.time_s[k + 1]:.3f} s")
    for label, changes in (("applied", {}), ("sent", {"predict_with_sent": True})):
        loop, phases, estimate = run(**changes)
        t, torque = loop.time_s, loop.damper_torque_pump_side_nm
        engaged = int(np.nonzero(phases == "ramp")[0][0])
        gap = np.abs(estimate - torque)[engaged:]
        recovered = engaged + int(np.nonzero(gap > 2.0)[0][-1]) + 1
        print(f"- predicting with the torque {label}: p-p over the last 0.2 s {np.ptp(torque[t >= 1.4]):.3f} N·m; "
              f"after the engagement at {t[engaged]:.3f} s the estimate is up to {gap.max():.1f} N·m off T_1, "
              f"within 2 N·m from {t[recovered] - t[engaged]:.3f} s after it")


def main() -> int:
    params = load_parameters()
    schedule = design_schedule(params, [3, 4], 1e-3)
    stick_front(params, schedule)
    sticking_designs(params)
    shift_variants(params, schedule)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
