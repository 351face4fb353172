"""The integrator figures of doc/integrator.md: error against cost, the accuracy grid, Radau,
continuity, fixed-step convergence and the isolation gap, from the current default, in one run.

    .venv/bin/python doc/scripts/measure_error_control.py [--quick] [--friction-step end|midpoint]
        [--coarsening margin|by_order]

The tables come from clutch_damper_ros.benchmarks.accuracy, the functions `clutch-damper bench`
prints from (`--accuracy-grid` for the grid and Radau).  Wall times: best of 3, on a shared
2-core machine.  ``--quick`` skips the grid, its Stribeck checks and the Radau runs (about 11 of the 12
minutes).  ``--friction-step`` runs every figure with that ``integrator.friction_step`` instead of
the default's (doc/integrator.md, "The friction step"), ``--coarsening`` that
``integrator.coarsening`` ("Coarsening by order").
"""

from __future__ import annotations

import sys
import time

import numpy as np

from clutch_damper_ros.benchmarks.accuracy import (
    STRIBECK_CYCLES, TARGET, accuracy_grid, bench_loop, cheapest_within, fixed_steps, grid_point, radau_check,
    tolerance, work_precision,
)
from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.inputs import paper_step
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.analyses.isolation import isolation_sweep
from clutch_damper_ros.model.reference import solve_reference
from clutch_damper_ros.model.simulation import compile_kernel


def table(header: list[str], rows: list[list[str]]) -> None:
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print()


def work_precision_tables(base) -> None:
    rows = work_precision(base, repeats=3)
    for case in dict.fromkeys(r.case for r in rows):
        mine = [r for r in rows if r.case == case]
        measure = "loop area" if case.startswith("6000") else "largest difference / peak"
        print(f"**{case}** (error: {measure} against fixed steps of 1 ms / 128)\n")
        table(["stepping", "error", "peak error", "largest torque difference [N·m]", "substeps", "kernel wall [ms]",
               "RTF"],
              [[r.stepping, f"{100 * r.error_rel:+.2f} %", f"{100 * r.peak_error_rel:+.2f} %",
                f"{r.largest_difference_nm:.3f}", str(r.substeps),
                f"{r.wall_ms:.1f}", f"{r.real_time_factor:.0f}"] for r in mine])
        fixed, controlled = cheapest_within(rows, case, False), cheapest_within(rows, case, True)
        if fixed and controlled:
            print(f"Within {100 * TARGET:.1f} %: the cheapest fixed step ({fixed.stepping}) takes {fixed.wall_ms:.1f} ms, "
                  f"the cheapest tolerance ({controlled.stepping}) {controlled.wall_ms:.1f} ms "
                  f"(×{controlled.wall_ms / fixed.wall_ms:.2f}).\n")


def grid_table(base) -> list:
    points = accuracy_grid(base)
    print(f"**Accuracy grid**: {sum(p.within for p in points)} of {len(points)} bench loops within "
          f"{100 * TARGET:.1f} % of the reference on loop area and peak torque (the reference: 1/100 of the "
          f"tolerance with a flat curve, 1/1000 with a Stribeck drop).\n")
    table(["formulation", "rpm", "μ_s", "μ_k/μ_s", "reference", "area error", "peak error", "largest diff [N·m]",
           "vs 1/10: area", "vs 1/10: largest diff [N·m]", "cycles", "cycle scatter", "standard error",
           "1/100 vs reference: area, peak", "substeps", "RTF"],
          [[p.formulation, f"{p.engine_speed_rpm:.0f}", f"{p.mu_s:g}", f"{p.mu_k_over_mu_s:g}",
            f"1/{1 / p.reference_scale:.0f}",
            f"{100 * p.area_error_rel:+.3f} %", f"{100 * p.peak_error_rel:+.3f} %", f"{p.largest_difference_nm:.3f}",
            f"{100 * p.tenth_area_rel:+.3f} %", f"{p.tenth_largest_difference_nm:.3f}",
            "last" if p.cycles_averaged == 1 else f"2–{p.cycles_averaged + 1}",
            "" if p.cycles_averaged == 1 else f"{100 * p.area_scatter_rel:.2f} %",
            "" if p.cycles_averaged == 1 else f"{100 * p.area_standard_error_rel:.2f} %",
            "" if p.cycles_averaged == 1
            else f"{100 * p.hundredth_area_rel:+.2f} %, {100 * p.hundredth_peak_rel:+.2f} %",
            str(p.substeps), f"{p.real_time_factor:.0f}"] for p in points])
    flat = [p for p in points if p.mu_k_over_mu_s == 1.0]
    drop = [p for p in points if p.mu_k_over_mu_s != 1.0]
    worst = max(drop, key=lambda p: abs(p.area_error_rel))
    print(f"Flat curve: largest area error {100 * max(abs(p.area_error_rel) for p in flat):.3f} %, largest sample "
          f"difference {max(p.largest_difference_nm for p in flat):.3f} N·m. Stribeck drop (means over cycles "
          f"2–{drop[0].cycles_averaged + 1}): {sum(p.within for p in drop)} of {len(drop)} within, the largest mean "
          f"area difference {100 * worst.area_error_rel:+.3f} % "
          f"({abs(worst.area_error_rel) / worst.area_standard_error_rel:.1f} standard errors; {worst.formulation}, "
          f"{worst.engine_speed_rpm:.0f} rpm, μ_s {worst.mu_s:g}); one cycle's "
          f"area scatters by {100 * min(p.area_scatter_rel for p in drop):.2f}–"
          f"{100 * max(p.area_scatter_rel for p in drop):.2f} % from cycle to cycle; last-cycle sample differences "
          f"{min(p.largest_difference_nm for p in drop):.1f}–{max(p.largest_difference_nm for p in drop):.1f} N·m "
          f"against 1/1000 and {min(p.tenth_largest_difference_nm for p in drop):.1f}–"
          f"{max(p.tenth_largest_difference_nm for p in drop):.1f} N·m against 1/10.\n")
    return points


CLEAR_OF_ZERO = {"bench.mean_windup_rad": 0.175, "bench.amplitude_rad": 0.125}  # stroke 0.05 -> 0.3 rad


def outside_lines(base, points) -> None:
    """The grid's loops outside the target again with the stroke clear of zero wind-up, where the
    consistent chain's ends change flange edges; and one of them in two fine fixed steps."""
    outside = [p for p in points if not p.within]
    for p in outside:
        clear = grid_point(base.with_overrides(CLEAR_OF_ZERO), p.formulation, p.engine_speed_rpm, p.mu_s,
                           p.mu_k_over_mu_s)
        noise = (f" ({abs(p.area_error_rel) / p.area_standard_error_rel:.1f} standard errors)"
                 if p.cycles_averaged > 1 else "")
        print(f"- {p.formulation}, {p.engine_speed_rpm:.0f} rpm, μ_s {p.mu_s:g}, μ_k/μ_s {p.mu_k_over_mu_s:g}: "
              f"{100 * p.area_error_rel:+.2f} %{noise}; stroke 0.05 → 0.3 rad: {100 * clear.area_error_rel:+.2f} % "
              f"({100 * clear.area_standard_error_rel:.2f} % standard error, {100 * clear.area_scatter_rel:.2f} % "
              f"scatter), peak {100 * clear.peak_error_rel:+.2f} %.")
    p = base.with_overrides({"arc_spring.formulation": "consistent", "friction.static_coefficient": 0.2,
                             "friction.kinetic_coefficient": 0.16})
    fine = [bench_loop(p.with_overrides(fixed_steps(1e-3 / n)), 1000.0, cycles=7) for n in (512, 2048)]
    print(f"- consistent, 1000 rpm, μ_s 0.2, μ_k 0.8 μ_s, stroke 0 → 0.3 rad, fixed 1 ms / 512 and / 2048: "
          f"{fine[0].area_j:.3f} and {fine[1].area_j:.3f} J over cycles 2–7, cycle to cycle "
          f"{100 * fine[0].area_scatter_rel:.2f} and {100 * fine[1].area_scatter_rel:.2f} %.")
    print()


def reference_convergence_lines(points) -> None:
    """Whether the reference has converged where the Stribeck curve drops: 1/100 of the tolerance
    against the grid's 1/1000."""
    drop = [p for p in points if p.mu_k_over_mu_s != 1.0]
    moves = [max(abs(p.hundredth_area_rel), abs(p.hundredth_peak_rel)) for p in drop]
    worst = drop[int(np.argmax(moves))]
    print(f"- 1/100 of the tolerance against 1/1000 of it, Stribeck drop: up to {100 * max(moves):.2f} % on area or "
          f"peak (median {100 * float(np.median(moves)):.2f} %; the largest: {worst.formulation}, "
          f"{worst.engine_speed_rpm:.0f} rpm, μ_s {worst.mu_s:g}, area {100 * worst.hundredth_area_rel:+.2f} %, peak "
          f"{100 * worst.hundredth_peak_rel:+.2f} %); {sum(m <= TARGET for m in moves)} of {len(drop)} within "
          f"{100 * TARGET:.1f} %.")
    print()


def tolerance_sequence_lines(base) -> None:
    """One Stribeck loop (consistent, 1000 rpm, mu_s 0.2) from the default tolerance down to
    1/10 000, with mu_k = 0.2 x 0.8 as the grid has it and with mu_k = 0.16, 3e-17 less."""
    for mu_k, label in ((0.2 * 0.8, "0.2 × 0.8 (the grid's)"), (0.16, "0.16")):
        q = base.with_overrides({"arc_spring.formulation": "consistent", "friction.static_coefficient": 0.2,
                                 "friction.kinetic_coefficient": mu_k})
        cells = []
        for scale in (1.0, 0.1, 0.01, 0.001, 3e-4, 1e-4):
            loop = bench_loop(q.with_overrides(tolerance(q, scale)), 1000.0, cycles=STRIBECK_CYCLES)
            cells.append(f"{scale:g}: {loop.area_j:.4f} J ({int(loop.result.stats['substeps'])} substeps)")
        print(f"- consistent, 1000 rpm, μ_s 0.2, μ_k {label}, the mean area over cycles 2–{STRIBECK_CYCLES} at the "
              "tolerance × " + ", ".join(cells) + ".")
    print()


def stribeck_scatter_lines(base) -> None:
    """Whether a Stribeck loop's cycle-to-cycle scatter is the stepping's or the model's: the same
    loop (consistent, 6000 rpm, mu_s 0.07, mu_k 0.8 mu_s) in fixed steps far below every time
    scale and at the default tolerance."""
    p = base.with_overrides({"friction.kinetic_coefficient": 0.8 * base["friction.static_coefficient"]})
    for label, over, cycles in (("fixed 1 ms / 512", fixed_steps(1e-3 / 512), 6),
                                ("fixed 1 ms / 2048", fixed_steps(1e-3 / 2048), 6),
                                ("default tolerance", {}, STRIBECK_CYCLES)):
        loop = bench_loop(p.with_overrides(over), 6000.0, cycles=cycles)
        print(f"- {label}: cycles 2–{cycles}, mean area {loop.area_j:.4f} J, cycle to cycle "
              f"{100 * loop.area_scatter_rel:.2f} % ({', '.join(f'{a:.3f}' for a in loop.cycle_areas_j)} J).")
    print()


def radau_lines(base) -> None:
    for ratio in (1.0, 0.8):
        c = radau_check(base, "consistent", 1000.0, ratio, rtols=(1e-6, 1e-7), max_wall_s=600.0)
        if c is None:
            print(f"- μ_k/μ_s = {ratio:g}: Radau did not finish in 600 s.")
            continue
        print(f"- μ_k/μ_s = {ratio:g}, 1000 rpm: the default tolerance against Radau rtol 1e-6 / 1e-7: area "
              f"{100 * c.kernel_area_error_rel[0]:+.3f} % / {100 * c.kernel_area_error_rel[1]:+.3f} %, largest "
              f"difference {c.kernel_largest_difference_nm[0]:.2f} / {c.kernel_largest_difference_nm[1]:.2f} N·m. "
              f"Radau 1e-6 against Radau 1e-7: area {100 * c.radau_area_change_rel:+.3f} %, largest difference "
              f"{c.radau_largest_change_nm:.2f} N·m ({c.radau_wall_s[0]:.0f} s and {c.radau_wall_s[1]:.0f} s).")
    print()


def continuity_lines(base) -> None:
    for ratio in (1.0, 0.8):
        for formulation in ("consistent", "paper"):
            p = base.with_overrides({"arc_spring.formulation": formulation, "bench.mean_windup_rad": 0.2,
                                     "friction.kinetic_coefficient": base["friction.static_coefficient"] * ratio})
            a = bench_loop(p, 2000.0).result.damper_torque_pump_side_nm
            changes = []
            for d in (1e-9, 2e-9, -1e-9):
                b = bench_loop(p.with_overrides({"bench.mean_windup_rad": 0.2 + d}), 2000.0).result
                changes.append(np.abs(a - b.damper_torque_pump_side_nm).max())
            print(f"- {formulation}, μ_k/μ_s = {ratio:g}: 1e-9, 2e-9, −1e-9 rad more stroke (2000 rpm, 0.2 ± 0.1 "
                  f"rad) move the torque by {', '.join(f'{c:.1e}' for c in changes)} N·m at most.")
    print()


def fixed_convergence(base) -> None:
    rows = []
    for formulation in ("consistent", "paper"):
        p = base.with_overrides({"arc_spring.formulation": formulation})
        ref = solve_reference(p, paper_step(p, 0.3), rtol=1e-8, atol_scale=1e-8, output_interval_s=1e-3)
        cells = [formulation]
        for h in (1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5):
            r = run_scenario(p.with_overrides(fixed_steps(h)), paper_step(p, 0.3), record_interval_s=1e-3)
            n = min(r.time_s.size, ref.time_s.size)
            cells.append(f"{np.abs(r.damper_torque_pump_side_nm[:n] - ref.damper_torque_pump_side_nm[:n]).max():.3f}")
        r = run_scenario(p, paper_step(p, 0.3), record_interval_s=1e-3)
        cells.append(f"{np.abs(r.damper_torque_pump_side_nm[:n] - ref.damper_torque_pump_side_nm[:n]).max():.3f}")
        rows.append(cells)
    print("Paper run, 0.3 s: largest torque difference [N·m] from Radau rtol 1e-8, sampled every 1 ms\n")
    table(["formulation", "fixed 1 ms", "0.5 ms", "0.25 ms", "0.125 ms", "0.0625 ms", "default tolerance"], rows)


def isolation_lines(base) -> None:
    rpm = np.array([1000.0, 2000.0, 3000.0, 3500.0, 4000.0, 5000.0, 6000.0])
    sweep = isolation_sweep(base, 3, rpm, 50.0, ("conventional",))
    gaps = [r.transmissibility()[0] / r.transmissibility(linear=True)[0] - 1.0 for r in sweep["conventional"]]
    print("Isolation, conventional model, order 2, 3rd gear, 50 N·m: time domain against the linear response "
          + ", ".join(f"{r:.0f} rpm {100 * g:+.2f} %" for r, g in zip(rpm, gaps)) + ".\n")


def main() -> None:
    quick = "--quick" in sys.argv
    base = load_parameters()
    for option, key in (("--friction-step", "integrator.friction_step"), ("--coarsening", "integrator.coarsening")):
        if option in sys.argv:
            value = sys.argv[sys.argv.index(option) + 1]
            base = base.with_overrides({key: value})
            print(f"({key}: {value})\n")
    compile_kernel()
    started = time.perf_counter()
    work_precision_tables(base)
    fixed_convergence(base)
    continuity_lines(base)
    isolation_lines(base)
    if not quick:
        points = grid_table(base)
        stribeck_scatter_lines(base)
        outside_lines(base, points)
        reference_convergence_lines(points)
        tolerance_sequence_lines(base)
        radau_lines(base)
    print(f"({time.perf_counter() - started:.0f} s)")


if __name__ == "__main__":
    main()
