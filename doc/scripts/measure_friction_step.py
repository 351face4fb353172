"""The friction step's figures of doc/integrator.md ("The friction step"), end against midpoint.

    .venv/bin/python doc/scripts/measure_friction_step.py [--quick | --grid | --long | --converged | --clutch | --estimate]

One coil's local error against RK4, a loop's area against the tolerance (the observed order),
where the consistent 6000 rpm loop differs, the paper run's peak, five hashed runs of the
midpoint step, both steps' speed taken in turns, the Stribeck grid points at mu_s 0.2 (the
grid's means over cycles 2-12) and the 6000 rpm stick-slip loop down to 1/10000 of the
tolerance.  About 14 minutes; ``--quick`` skips the last two (about 12 of them); ``--grid`` runs
the whole accuracy grid with the midpoint step instead (10 minutes), ``--long`` the stick-slip
loops' means over 59 cycles (6 minutes), ``--converged`` the Stribeck points against 3e-5 of the
tolerance (15 minutes), ``--clutch`` the clutch's lock with each step (1 minute), ``--estimate``
whether the control holds its tolerance, grid step by grid step (1 minute).  The functions are clutch_damper_ros.benchmarks.
friction_step's and .accuracy's.
"""

from __future__ import annotations

import hashlib
import sys
import time
from pathlib import Path

import numpy as np

from clutch_damper_ros.benchmarks.accuracy import TARGET, accuracy_grid, bench_loop, grid_point, tolerance
from clutch_damper_ros.benchmarks.friction_step import (MU_S, STATE_PARTS, area_order, clutch_lock,
                                                        clutch_lock_closed_form, paper_peak, sliding_coil_error,
                                                        tolerance_held)
from clutch_damper_ros.inputs import paper_step
from clutch_damper_ros.inputs.scenarios import named
from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.model.simulation import Result
from clutch_damper_ros.runs import ScenarioRun, run_scenario

sys.path.insert(0, str(Path(__file__).resolve().parent))
from measure_error_control import table  # noqa: E402  (this folder's markdown table)

STEPS = ("end", "midpoint")


def one_coil() -> None:
    hs = (2e-4, 1e-4, 5e-5)
    print("**One coil**, sliding at 5 cm/s with |N| and the push varying inside the step "
          "(benchmarks.friction_step.sliding_coil_error): |v1 - v(h)| against RK4 over 2000 substeps, "
          "and its fall as h halves (4: local error h^2, first order; 8: h^3, second order).\n")
    rows = []
    for mu_k, curve in ((MU_S, "flat"), (0.08, "Stribeck, mu_k 0.08")):
        for step in STEPS:
            e = [sliding_coil_error(mu_k, h, step) for h in hs]
            rows.append([curve, step] + [f"{x:.2e}" for x in e] + [f"{e[0] / e[1]:.2f}, {e[1] / e[2]:.2f}"])
    table(["curve", "step", "h 0.2 ms [m/s]", "0.1 ms", "0.05 ms", "ratios"], rows)


def orders() -> None:
    params = load_parameters().with_overrides({"friction.static_coefficient": 0.2})
    cases = ((1000.0, 1.0, (1.0, 0.3, 0.1, 0.03, 0.01)), (6000.0, 1.0, (1.0, 0.3, 0.1, 0.03, 0.01)),
             (1000.0, 0.8, (1.0, 0.3, 0.1, 0.03)))
    print("**The area against the tolerance**, consistent, mu_s 0.2, against 1/1000 of the tolerance "
          "(Stribeck: means over cycles 2-12); the order: the slope of log |error| against log tolerance.\n")
    rows = []
    for rpm, ratio, scales in cases:
        for step in STEPS:
            o = area_order(params, step, rpm, ratio, scales=scales)
            first = step == STEPS[0]
            rows.append([f"{rpm:.0f} (x {', '.join(f'{s:g}' for s in scales)})" if first else f"{rpm:.0f}",
                         "flat" if ratio == 1.0 else f"mu_k {ratio} mu_s", step,
                         ", ".join(f"{100 * e:+.3f} %" for e in o.area_errors_rel), f"{o.order:.2f}",
                         ", ".join(str(n) for n in o.substeps)])
    table(["rpm (tolerance x)", "curve", "step", "area error", "order", "substeps"], rows)


def stribeck_grid() -> None:
    params = load_parameters()
    print("**The Stribeck grid points at mu_s 0.2** (mu_k 0.8 mu_s), each step against its own "
          "reference at 1/1000 of the tolerance, means over cycles 2-12 (doc/integrator.md's grid).\n")
    rows = []
    for formulation, rpm in (("consistent", 1000.0), ("consistent", 2000.0), ("consistent", 4000.0),
                             ("consistent", 6000.0), ("paper", 1000.0)):
        for step in STEPS:
            g = grid_point(params.with_overrides({"integrator.friction_step": step}), formulation, rpm, 0.2, 0.8)
            rows.append([formulation, f"{rpm:.0f}", step, f"{100 * g.area_error_rel:+.2f} %",
                         f"{100 * g.peak_error_rel:+.2f} %", f"{100 * g.area_standard_error_rel:.2f} %",
                         "yes" if g.within else "no", str(g.substeps)])
    table(["formulation", "rpm", "step", "area", "peak", "standard error", f"within {100 * TARGET:.1f} %",
           "substeps"], rows)


def stick_slip_at_6000_rpm(cycles: int = 24) -> None:
    """consistent, 6000 rpm, mu_s 0.2, mu_k 0.16: the mean area over cycles 2..24 at tolerances
    down to 1/10000, for both steps (does the loop converge at all?)."""
    params = load_parameters().with_overrides({"friction.static_coefficient": 0.2, "friction.kinetic_coefficient": 0.16})
    print(f"**consistent, 6000 rpm, mu_s 0.2, mu_k 0.16**, the mean area over cycles 2-{cycles} "
          f"(standard error of the mean) at each tolerance:\n")
    rows = []
    for scale in (1.0, 1e-3, 3e-4, 1e-4):
        row = [f"{scale:g}"]
        for step in STEPS:
            p = params.with_overrides({"integrator.friction_step": step})
            loop = bench_loop(p.with_overrides(tolerance(p, scale)), 6000.0, cycles=cycles)
            row += [f"{loop.area_j:.3f} J ({100 * loop.area_standard_error_rel:.2f} %)",
                    str(int(loop.result.stats["substeps"]))]
        rows.append(row)
    table(["tolerance x", "area, end", "substeps", "area, midpoint", "substeps"], rows)


def where_6000_rpm_differs() -> None:
    """consistent, 6000 rpm, mu_s 0.2, flat curve, stroke 0.05 -> 0.3 rad: where the default
    tolerance's last cycle differs from 1/1000 of it, and the paper formulation's area beside."""
    clear = {"friction.static_coefficient": 0.2, "friction.kinetic_coefficient": 0.2,
             "bench.mean_windup_rad": 0.175, "bench.amplitude_rad": 0.125}
    for formulation in ("consistent", "paper"):
        p = load_parameters().with_overrides({**clear, "arc_spring.formulation": formulation})
        loop, ref = bench_loop(p, 6000.0), bench_loop(p.with_overrides(tolerance(p, 1e-3)), 6000.0)
        n = min(loop.torque_nm.size, ref.torque_nm.size)
        d = loop.torque_nm[:n] - ref.torque_nm[:n]
        w = loop.result.windup_rad[-loop.torque_nm.size:][:n]
        onset = int(np.argmax(np.abs(ref.torque_nm[:n]) > 1.0))  # where the spring takes torque on loading
        worst = int(np.argmax(np.abs(d)))
        print(f"- {formulation}, 6000 rpm, mu_s 0.2, flat, stroke 0.05 -> 0.3 rad, the default tolerance against "
              f"1/1000 of it: area {100 * (loop.area_j / ref.area_j - 1):+.3f} %, largest difference "
              f"{d[worst]:+.2f} N·m at {w[worst]:.4f} rad ({ref.torque_nm[worst]:.1f} N·m); the spring takes torque "
              f"from {w[onset]:.4f} rad on loading, and from there on the difference is {np.median(d[onset:onset + 40]):+.2f} "
              f"N·m (median of the next 40 samples), {np.median(d[n // 2:]):+.2f} N·m over the unloading half.")
    print()


def peaks_and_bits() -> None:
    params = load_parameters()
    rows = []
    for elements in (10, 40):
        for step in STEPS:
            peak, substeps = paper_peak(params, step, elements)
            rows.append([str(elements), step, f"{peak:.3f}", str(substeps)])
    print("**The paper run** (0.3 s), peak damper torque (the paper: 145 N·m):\n")
    table(["J", "step", "peak [N·m]", "substeps"], rows)
    p = params.with_overrides({"integrator.friction_step": "midpoint"})
    digests = set()
    for _ in range(5):
        r = run_scenario(p, paper_step(p, 0.3), record_interval_s=1e-3)
        digests.add(hashlib.sha256(r.damper_torque_pump_side_nm.tobytes() + r.element_displacement_m.tobytes()).hexdigest()[:16])
    print(f"Five runs of the paper run with the midpoint step: {len(digests)} distinct hash(es) "
          f"({', '.join(sorted(digests))}).\n")


def speed(rounds: int = 5) -> None:
    """0.2 s of the paper run (measure_speed.py's case), end and midpoint taking turns in one
    process, best of ``rounds``: the ratio is read within this run."""
    params = load_parameters()
    best: dict = {}
    for _ in range(rounds):
        for elements in (10, 40):
            for formulation in ("consistent", "paper"):
                for step in STEPS:
                    p = params.with_overrides({"arc_spring.elements": elements, "arc_spring.formulation": formulation,
                                               "integrator.friction_step": step})
                    r = run_scenario(p, paper_step(p, 0.2), record_interval_s=1e-3)
                    key = (elements, formulation, step)
                    if key not in best or r.wall_time_s < best[key].wall_time_s:
                        best[key] = r
    print(f"**Speed**, 0.2 s of the paper run (measure_speed.py's case), the two steps taking turns in one "
          f"process, best of {rounds}:\n")
    rows = []
    for elements in (10, 40):
        for formulation in ("consistent", "paper"):
            end, mid = best[(elements, formulation, "end")], best[(elements, formulation, "midpoint")]
            rows.append([str(elements), formulation] + [f"{0.2 / r.wall_time_s:.0f}" for r in (end, mid)]
                        + [str(int(r.stats["substeps"])) for r in (end, mid)]
                        + [f"×{end.wall_time_s / mid.wall_time_s:.2f}"])
    table(["J", "formulation", "RTF end", "RTF midpoint", "substeps end", "substeps midpoint",
           "midpoint's speed / end's"], rows)


def long_means(cycles: int = 60) -> None:
    """consistent, mu_s 0.2, mu_k 0.8 mu_s, 6000 and 4000 rpm: the mean area over cycles 2..60
    and over each half of them, both steps, at the tolerance and 1/1000 of it (``--long``,
    6 minutes): are the grid's 11-cycle means a measure at all there?"""
    params = load_parameters().with_overrides({"friction.static_coefficient": 0.2,
                                               "friction.kinetic_coefficient": 0.2 * 0.8})
    print(f"**Long means**, consistent, mu_s 0.2, mu_k 0.8 mu_s: the mean area over cycles 2-{cycles} "
          "(its standard error, counting the cycles as independent) and over each half of them:\n")
    rows = []
    for rpm in (6000.0, 4000.0):
        for scale in (1.0, 1e-3):
            for step in STEPS:
                p = params.with_overrides({"integrator.friction_step": step})
                loop = bench_loop(p.with_overrides(tolerance(p, scale)), rpm, cycles=cycles)
                a, half = loop.cycle_areas_j, loop.cycle_areas_j.size // 2
                rows.append([f"{rpm:.0f}", f"{scale:g}", step, f"{loop.area_j:.3f} J",
                             f"{100 * loop.area_standard_error_rel:.2f} %", f"{a[:half].mean():.3f} J",
                             f"{a[half:].mean():.3f} J"])
    table(["rpm", "tolerance x", "step", "mean area", "standard error", "first half", "second half"], rows)


def against_a_converged_reference(scale: float = 3e-5) -> None:
    """The Stribeck grid points at mu_s 0.2 (cycles 2-12, as the grid) at the default tolerance,
    each step against the two steps' loops at ``scale`` x the tolerance, which agree where the
    loop has converged (``--converged``, 15 minutes): is 1/1000 of the tolerance converged?"""
    params = load_parameters().with_overrides({"friction.static_coefficient": 0.2,
                                               "friction.kinetic_coefficient": 0.2 * 0.8})
    print(f"**Against {scale:g} x the tolerance**, mu_s 0.2, mu_k 0.8 mu_s, means over cycles 2-12: the "
          "two steps' references there, the grid's reference (1/1000) and the default tolerance against "
          "their mean:\n")
    rows = []
    for formulation, rpm in (("consistent", 1000.0), ("consistent", 2000.0), ("consistent", 4000.0),
                             ("paper", 1000.0), ("paper", 2000.0), ("paper", 4000.0)):
        p = params.with_overrides({"arc_spring.formulation": formulation})
        loops = {(step, s): bench_loop(q.with_overrides(tolerance(q, s)), rpm, cycles=12)
                 for step in STEPS for q in [p.with_overrides({"integrator.friction_step": step})]
                 for s in (1.0, 1e-3, scale)}
        converged = 0.5 * (loops[("end", scale)].area_j + loops[("midpoint", scale)].area_j)
        apart = loops[("midpoint", scale)].area_j / loops[("end", scale)].area_j - 1.0
        peak = 0.5 * (loops[("end", scale)].peak_nm + loops[("midpoint", scale)].peak_nm)
        rel = {key: loop.area_j / converged - 1.0 for key, loop in loops.items()}
        rows.append([formulation, f"{rpm:.0f}", f"{converged:.4f} J", f"{100 * apart:+.2f} %",
                     f"{100 * rel[('end', 1e-3)]:+.2f} %", f"{100 * rel[('midpoint', 1e-3)]:+.2f} %",
                     f"{100 * rel[('end', 1.0)]:+.2f} %", f"{100 * rel[('midpoint', 1.0)]:+.2f} %",
                     f"{100 * (loops[('end', 1.0)].peak_nm / peak - 1):+.2f} %",
                     f"{100 * (loops[('midpoint', 1.0)].peak_nm / peak - 1):+.2f} %"])
    table(["formulation", "rpm", f"area at {scale:g}", "midpoint's against end's there", "1/1000, end",
           "1/1000, midpoint", "default, end", "default, midpoint", "peak, end", "peak, midpoint"], rows)


def midpoint_grid() -> None:
    """doc/integrator.md's whole grid (32 loops) with the midpoint step (``--grid``, 10 minutes)."""
    points = accuracy_grid(load_parameters().with_overrides({"integrator.friction_step": "midpoint"}))
    print(f"**The grid with the midpoint step**: {sum(p.within for p in points)} of {len(points)} loops within "
          f"{100 * TARGET:.1f} % on area and peak. Outside:\n")
    for p in points:
        if not p.within:
            print(f"- {p.formulation}, {p.engine_speed_rpm:.0f} rpm, mu_s {p.mu_s:g}, mu_k/mu_s {p.mu_k_over_mu_s:g}: "
                  f"area {100 * p.area_error_rel:+.2f} % ({100 * p.area_standard_error_rel:.2f} % standard error), "
                  f"peak {100 * p.peak_error_rel:+.2f} %")
    print()


def clutch() -> None:
    """The clutch with the two steps (``--clutch``, 1 minute): the lock against its closed form as
    the grid step halves, and the two installations' launches at 1 ms against 0.25 ms."""
    exact = clutch_lock_closed_form()
    print(f"**The clutch**, slipping from 100 rad/s with mu_c from 0.15 (no slip) to 0.45 (100 rad/s), the "
          f"engine side holding its speed, one inertia after it (benchmarks.friction_step.clutch_lock): its "
          f"lock against the closed form J / C1 ln(1 + C1 s0 / C0) = {1e3 * exact:.4f} ms, and the error's fall "
          f"as the grid step halves (2: first order, 4: second).\n")
    hs = (2e-3, 1e-3, 5e-4, 2.5e-4)
    rows = []
    for step in STEPS:
        e = [clutch_lock(h, step) - exact for h in hs]
        rows.append([step] + [f"{1e6 * x:+.3f} µs" for x in e] + [", ".join(f"{a / b:.2f}" for a, b in zip(e, e[1:]))])
    table(["step"] + [f"grid step {1e3 * h:g} ms" for h in hs] + ["ratios"], rows)
    print("**The launches** (the default's mu_c 0.27 -> 0.30 over 100 rad/s), lock instant and clutch "
          "heat at the 1 ms grid step, against the midpoint step at 0.25 ms:\n")
    rows = []
    for config in ("config/default.yaml", "config/dmf.yaml"):
        runs = {}
        for step, h in (("end", 1e-3), ("midpoint", 1e-3), ("midpoint", 2.5e-4)):
            p = load_parameters(config).with_overrides({"integrator.friction_step": step, "integrator.time_step_s": h})
            run = ScenarioRun(p, named(p, "launch"), 1e-3, chunk_s=1.0)
            result = Result.concatenate(list(run.chunks()))
            runs[(step, h)] = (run.clutch.log.locks[0], float(result.ledger["clutch_heat_j"][-1]))
        lock, heat = runs[("midpoint", 2.5e-4)]
        for step in STEPS:
            l1, q1 = runs[(step, 1e-3)]
            rows.append([config, step, f"{l1:.5f} s", f"{1e6 * (l1 - lock):+.1f} µs", f"{q1:.2f} J",
                         f"{100 * (q1 / heat - 1):+.4f} %"])
    table(["installation", "step", "lock", "against 0.25 ms", "clutch heat", "against 0.25 ms"], rows)


def estimate_held() -> None:
    params = load_parameters()
    print("**Whether the control holds its tolerance** (benchmarks.friction_step.tolerance_held): each grid "
          "step of the controlled run against a run at 1e-4 x the tolerance started from the same state, "
          "weighed as the estimate weighs the state, over the sum of the tolerances its substeps were held to. "
          "The bench loops: mu_s 0.2, mu_k 0.8 mu_s, 3 cycles (1.5 s).\n")
    rows, overs, held = [], [], {}
    for case, label in (("paper", "paper run, 0.3 s"), ("1000", "bench loop, 1000 rpm"), ("6000", "bench loop, 6000 rpm")):
        for step in STEPS:
            r = held[label, step] = tolerance_held(params, case, step)
            over = np.nonzero(r.ratios > 1.0)[0]
            parts = np.bincount(r.largest_in[over], minlength=len(STATE_PARTS))
            rows.append([label, step, str(r.substeps), f"{np.median(r.ratios):.3f}",
                         f"{np.quantile(r.ratios, 0.99):.2f}", f"{r.ratios.max():.2f}",
                         f"{100 * r.over():.1f} % ({over.size})",
                         ", ".join(f"{STATE_PARTS[i]} {n}" for i, n in enumerate(parts) if n) or "-"])
            overs.append((label, step, over, r.grid_step_s, r.worst))
    table(["case", "step", "substeps", "median", "99th percentile", "largest", "grid steps over 1",
           "largest there in"], rows)

    def span(x, scale=1e3):
        return f"{scale * x.min():.2f} to {scale * x.max():.2f}"

    for label, step, over, h, w in overs:
        if over.size:
            spans, first = [], over[0]
            for a, b in zip(over, list(over[1:]) + [None]):
                if b != a + 1:
                    spans.append(f"{first * h * 1e3:.0f}-{(a + 1) * h * 1e3:.0f}")
                    if b is not None:
                        first = b
            print(f"- {label}, {step}: over 1 in the grid steps at {', '.join(spans[:12])} ms"
                  + (f" and {len(spans) - 12} more spans" if len(spans) > 12 else ""))
        k = w["grid_step"]
        print(f"  - the largest, x{w['ratio']:.2f}, in the grid step at {k * h * 1e3:.0f}-{(k + 1) * h * 1e3:.0f} ms "
              f"({w['substeps']} substep{'s' if w['substeps'] > 1 else ''}): the coils' velocities from "
              f"{span(w['v0'])} mm/s to {span(w['v1'])} mm/s, the fine run's to {span(w['v_fine'])} mm/s; "
              f"their bristles from {span(w['z0'], 1e6)} µm to {span(w['z1'], 1e6)} µm, the fine run's to "
              f"{span(w['z_fine'], 1e6)} µm; |N_i| {w['normal'].min():.0f}-{w['normal'].max():.0f} N")
    print()
    for scale in (1e-3, 1e-5):
        figures = []
        for step in STEPS:
            r = tolerance_held(params, "paper", step, reference_scale=scale)
            figures.append(f"{step} {100 * r.over():.1f} % over, median {np.median(r.ratios):.3f}, "
                           f"largest {r.ratios.max():.2f}")
        print(f"- the paper run against a fine run at {scale:g} x the tolerance: {'; '.join(figures)}")
    print()
    print("**The estimate against the error**, by the substeps a grid step took (after the first 60 ms: the "
          "paper run rolls steadily before its step at 50 ms): the largest estimate the control kept in the "
          "grid step and the grid step's error over its substeps' tolerance, medians; with one substep the "
          "two are the same substep's, and their ratio (the median over the grid steps whose estimate is 0.01 "
          "or more, how many in brackets) says how far the estimate is from the error.\n")
    rows = []
    for (label, step), r in held.items():
        after = slice(60, None) if label.startswith("paper") else slice(None)
        n_all, est_all, err_all = r.substeps_per_step[after], r.estimates[after], r.ratios[after]
        for n in (1, 2, 4, 8):
            sel = (n_all == n) & (est_all > 0.0)
            if sel.sum() >= 5:
                judged = sel & (est_all >= 0.01)  # below, both are rounding: the coils at rest
                rows.append([label, step, str(n), str(int(sel.sum())), f"{np.median(est_all[sel]):.3f}",
                             f"{np.median(err_all[sel]):.3f}",
                             f"{np.median(err_all[judged] / est_all[judged]):.2f} ({int(judged.sum())})"
                             if n == 1 and judged.sum() >= 5 else ""])
    table(["case", "step", "substeps in the grid step", "grid steps", "estimate", "error", "error / estimate"],
          rows)
    radau_by_tolerance(params)


def radau_by_tolerance(params, scales=(1.0, 0.3, 0.1, 0.01)) -> None:
    from clutch_damper_ros.model.reference import solve_reference
    ref = solve_reference(params, paper_step(params, 0.3), rtol=1e-8, atol_scale=1e-8, output_interval_s=1e-3)
    print("**The paper run against Radau** (rtol 1e-8, 0.3 s sampled every 1 ms), the damper torque at each "
          "tolerance:\n")
    rows = []
    for step in STEPS:
        for scale in scales:
            p = params.with_overrides({"integrator.friction_step": step, **tolerance(params, scale)})
            r = run_scenario(p, paper_step(p, 0.3), record_interval_s=1e-3)
            n = min(r.time_s.size, ref.time_s.size)
            d = r.damper_torque_pump_side_nm[:n] - ref.damper_torque_pump_side_nm[:n]
            i = int(np.argmax(np.abs(d)))
            rows.append([step, f"{scale:g}", f"{abs(d[i]):.3f}", f"{r.time_s[i] * 1e3:.0f}",
                         f"{np.sqrt(np.mean(d * d)):.4f}", f"{r.stats['substeps']:.0f}"])
    table(["step", "tolerance x", "largest difference [N·m]", "at [ms]", "RMS [N·m]", "substeps"], rows)


def main() -> None:
    modes = {"--clutch": clutch, "--estimate": estimate_held, "--grid": midpoint_grid, "--long": long_means,
             "--converged": against_a_converged_reference}
    for flag, mode in modes.items():
        if flag in sys.argv[1:]:
            mode()
            return
    quick = "--quick" in sys.argv[1:]
    start = time.perf_counter()
    one_coil()
    orders()
    where_6000_rpm_differs()
    peaks_and_bits()
    speed()
    if not quick:
        stribeck_grid()
        stick_slip_at_6000_rpm()
    print(f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
