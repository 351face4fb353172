"""The README's error-control figures (Integrator): error against cost, fixed step against the
controlled one, on the 6000 rpm bench loop and the paper run, in one run.

    .venv/bin/python docs/measure_error_control.py

References: the same run in fixed steps of 1 ms / 128.  Costs: the kernel's wall time, best of
3 (the machine is shared), and the substeps taken.
"""

from __future__ import annotations

import time

import numpy as np

from clutch_damper_ros.model import load_parameters, paper_step, run_scenario
from clutch_damper_ros.model.analysis import last_cycle, loop_figures
from clutch_damper_ros.model.scenarios import bench_hysteresis, rpm_to_rad_per_s

FIXED = [1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5]
TOLERANCES = [1e-2, 3e-3, 1e-3, 1e-4]


def settings(fixed_step_s=None, rtol=None):
    if fixed_step_s is not None:
        return {"integrator.error_control": False, "integrator.time_step_s": fixed_step_s}
    return {"integrator.relative_tolerance": rtol, "integrator.absolute_tolerance_nm": 10.0 * rtol}


def timed(p, scenario, repeats=3):
    best, result = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        result = run_scenario(p, scenario, record_interval_s=1e-3)
        best = min(best, time.perf_counter() - start)
    return result, best


def bench_case(base, rpm, **over):
    p = base.with_overrides(over)
    scenario = bench_hysteresis(p, rpm_to_rad_per_s(rpm))
    result, wall = timed(p, scenario)
    rows = last_cycle(result, scenario.bench.frequency_hz)
    area = loop_figures(result.windup_rad[rows], result.damper_torque_pump_side_nm[rows], result.time_s[rows],
                        scenario.bench.frequency_hz).loop_area_j
    return area, result, wall


def table(title, rows):
    print(f"\n{title}\n| stepping | error | largest torque difference [N*m] | substeps | kernel wall [ms] |")
    print("|---|---|---|---|---|")
    for row in rows:
        print("| " + " | ".join(row) + " |")


def main() -> None:
    base = load_parameters()
    for label, extra in (("mu = 0.07", {}), ("mu = 0.2", {"friction.static_coefficient": 0.2,
                                                          "friction.kinetic_coefficient": 0.2})):
        ref_area, ref, _ = bench_case(base, 6000.0, **extra, **settings(1e-3 / 128))
        rows = []
        for h in FIXED:
            area, r, wall = bench_case(base, 6000.0, **extra, **settings(h))
            rows.append((f"fixed {h * 1e3:g} ms", f"{100 * (area / ref_area - 1):+.2f} % loop area",
                         f"{np.abs(r.damper_torque_pump_side_nm - ref.damper_torque_pump_side_nm).max():.3f}",
                         f"{r.stats['substeps']:.0f}", f"{1e3 * wall:.1f}"))
        for rtol in TOLERANCES:
            area, r, wall = bench_case(base, 6000.0, **extra, **settings(rtol=rtol))
            rows.append((f"controlled rtol {rtol:g}", f"{100 * (area / ref_area - 1):+.2f} % loop area",
                         f"{np.abs(r.damper_torque_pump_side_nm - ref.damper_torque_pump_side_nm).max():.3f}",
                         f"{r.stats['substeps']:.0f}", f"{1e3 * wall:.1f}"))
        table(f"6000 rpm bench loop, {label} (reference area {ref_area:.3f} J)", rows)

    scenario = paper_step(base)
    ref, _ = timed(base.with_overrides(settings(1e-3 / 128)), scenario, 1)
    peak = ref.damper_torque_pump_side_nm.max()
    rows = []
    for label, over in [*((f"fixed {h * 1e3:g} ms", settings(h)) for h in FIXED[1:4]),
                        *((f"controlled rtol {rtol:g}", settings(rtol=rtol)) for rtol in TOLERANCES)]:
        r, wall = timed(base.with_overrides(over), scenario)
        rows.append((label, f"peak {r.damper_torque_pump_side_nm.max():.3f} N*m ({peak:.3f})",
                     f"{np.abs(r.damper_torque_pump_side_nm - ref.damper_torque_pump_side_nm).max():.3f}",
                     f"{r.stats['substeps']:.0f}", f"{1e3 * wall:.1f} (RTF {0.6 / wall:.0f})"))
    table("Paper run, 0.6 s, consistent formulation", rows)


if __name__ == "__main__":
    main()
