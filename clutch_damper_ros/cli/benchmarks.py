"""Speed and accuracy: bench, bench-scale, node-bench."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from .. import __version__
from ..model.parameters import Parameters
from ..runs.runner import run_scenario
from ..inputs.scenarios import paper_step
from ..units import rpm_to_rad_per_s
from ..model.simulation import Result, compile_kernel
from .common import add_model_options, out_dir, parameters_from, write_json
from .numbers import nonnegative, positive, positive_int


def _timed_run(params: Parameters, scenario, repeats: int) -> Result:
    best = None
    for _ in range(repeats):
        result = run_scenario(params, scenario, record_interval_s=1e-3)
        if best is None or result.wall_time_s < best.wall_time_s:
            best = result
    return best


def cmd_bench(args: argparse.Namespace) -> int:
    from ..model.reference import solve_reference

    base = parameters_from(args)
    rows = []
    ratio = base.overall_ratio(base["paper_step.gear"])
    started = time.perf_counter()
    # compile time, reported apart: first call of the kernel and of the reference RHS
    compile_kernel_s = compile_kernel()
    print(f"compile (or cache load) of the kernel: {compile_kernel_s:.2f} s, not in the figures below")
    header = f"{'integrator':<28}{'J':>4}{'rpm':>7}{'RTF':>10}{'peak N*m':>11}{'peak err':>10}"
    print(header)
    for elements in args.elements_list:
        for rpm in args.speeds_rpm:
            for formulation in args.formulations:
                speed = rpm_to_rad_per_s(rpm) / ratio * base["vehicle.tyre_radius_m"]
                params = base.with_overrides({"arc_spring.elements": elements, "arc_spring.formulation": formulation,
                                              "paper_step.initial_vehicle_speed_m_per_s": speed})
                scenario = paper_step(params, args.duration)
                reference = solve_reference(params, scenario, rtol=args.reference_rtol, atol_scale=args.reference_rtol)
                ref_peak = float(reference.damper_torque_pump_side_nm.max())
                result = _timed_run(params, scenario, args.repeats)
                rows.append({"integrator": f"kernel {formulation}", "formulation": formulation, "elements": elements, "engine_speed_rpm": rpm,
                             "time_step_s": result.time_step_s,
                             "real_time_factor": result.real_time_factor,
                             "peak_damper_torque_nm": result.stats["peak_damper_torque_nm"],
                             "peak_error_rel": result.stats["peak_damper_torque_nm"] / ref_peak - 1.0,
                             "wall_ms_per_simulated_s": 1e3 / result.real_time_factor,
                             "solves_per_step": result.stats["mean_solves_per_step"]})
                if not args.no_baseline:
                    baseline = solve_reference(params, scenario, rtol=args.baseline_rtol, atol_scale=args.baseline_rtol)
                    rows.append({"integrator": f"solve_ivp Radau rtol={args.baseline_rtol:g}", "formulation": formulation, "elements": elements,
                                 "engine_speed_rpm": rpm, "real_time_factor": baseline.real_time_factor,
                                 "peak_damper_torque_nm": float(baseline.damper_torque_pump_side_nm.max()),
                                 "peak_error_rel": float(baseline.damper_torque_pump_side_nm.max()) / ref_peak - 1.0})
                rows.append({"integrator": f"reference Radau rtol={args.reference_rtol:g}", "formulation": formulation, "elements": elements,
                             "engine_speed_rpm": rpm, "real_time_factor": reference.real_time_factor,
                             "peak_damper_torque_nm": ref_peak, "peak_error_rel": 0.0})
                for row in rows[-(3 if not args.no_baseline else 2):]:
                    print(f"{row['integrator']:<28}{row['elements']:>4}{row['engine_speed_rpm']:>7.0f}"
                          f"{row['real_time_factor']:>10.2f}{row['peak_damper_torque_nm']:>11.3f}{row['peak_error_rel']:>10.2%}")
                if not args.no_baseline:
                    print(f"{'speed-up kernel / baseline':<28}{elements:>4}{rpm:>7.0f}"
                          f"{rows[-3]['real_time_factor'] / rows[-2]['real_time_factor']:>10.0f}x")
                sys.stdout.flush()
    kernel_rows = [r for r in rows if r["integrator"].startswith("kernel")]
    for r in kernel_rows:
        print(f"kernel {r['formulation']:<10} J = {r['elements']:>3} at {r['engine_speed_rpm']:.0f} rpm: "
              f"{r['wall_ms_per_simulated_s']:.2f} ms per simulated second, {r['solves_per_step']:.2f} solves per step")
    for r in kernel_rows:  # the same run times both: the consistent formulation's cost over the paper's
        paper = [q for q in kernel_rows if q["formulation"] == "paper" and q["elements"] == r["elements"]
                 and q["engine_speed_rpm"] == r["engine_speed_rpm"]]
        if r["formulation"] != "paper" and paper:
            print(f"{r['formulation']} / paper cost at J = {r['elements']}, {r['engine_speed_rpm']:.0f} rpm: "
                  f"x{r['wall_ms_per_simulated_s'] / paper[0]['wall_ms_per_simulated_s']:.2f}")
    default_rows = [r for r in kernel_rows if r["formulation"] == args.formulations[0]]
    for rpm in args.speeds_rpm:
        by_j = {r["elements"]: r["wall_ms_per_simulated_s"] for r in default_rows if r["engine_speed_rpm"] == rpm}
        if len(by_j) > 1:
            lo_j, hi_j = min(by_j), max(by_j)
            print(f"cost growth {lo_j} -> {hi_j} elements at {rpm:.0f} rpm: x{by_j[hi_j] / by_j[lo_j]:.2f} "
                  f"for x{hi_j / lo_j:.1f} elements")
    extra = {"scenarios": _print_scenarios(base, args.repeats)}
    if not args.no_work_precision:
        extra["work_precision"] = _print_work_precision(base, args.repeats)
    if args.accuracy_grid:
        extra["accuracy_grid"] = _print_accuracy_grid(base)
    print(f"bench wall time {time.perf_counter() - started:.1f} s; simulated {args.duration} s per case, "
          f"kernel best of {args.repeats}")
    if args.json:
        write_json(args.json, {"rows": rows, "compile_time_s": compile_kernel_s, "duration_s": args.duration,
                                "software_version": __version__, **extra})
        print(f"wrote {args.json}")
    return 0


def _print_scenarios(base: Parameters, repeats: int) -> list[dict]:
    """The engine's and the clutch's scenarios (doc/model.md s7-s8) at the default, a tick at a
    time, against the paper run's real-time factor in the same session."""
    from ..inputs.scenarios import named

    print("\nscenarios with the engine and the clutch (the default), best of "
          f"{repeats}, against the paper run in this session:")
    paper = _timed_run(base, paper_step(base), repeats).real_time_factor
    rows = []
    for name in ("engine_start", "idle", "idle_in_gear", "launch", "stall"):
        result = _timed_run(base, named(base, name), repeats)
        heat = float(result.ledger["clutch_heat_j"][-1])
        locks = int(np.sum(np.diff(result.clutch_locked) > 0.5))
        rows.append({"scenario": name, "duration_s": float(result.time_s[-1]), "real_time_factor": result.real_time_factor,
                     "against_paper_run": result.real_time_factor / paper, "clutch_energy_j": heat, "locks": locks})
        print(f"{name:<14}{result.time_s[-1]:>5.1f} s  RTF {result.real_time_factor:>7.1f}  "
              f"x{result.real_time_factor / paper:.3f} of the paper run's {paper:.0f}; clutch {heat / 1e3:.3f} kJ, "
              f"{locks} lock{'s' if locks != 1 else ''}")
    return rows


def _print_work_precision(base: Parameters, repeats: int) -> list[dict]:
    from dataclasses import asdict

    from ..benchmarks.accuracy import TARGET, cheapest_within, work_precision

    print("\nwork-precision (references: the same run in fixed steps of 1 ms / 128; error: loop area on the "
          "bench, the largest torque difference over the peak on the paper run; within 0.5 % means error and "
          "peak error both)")
    print(f"{'case':<34}{'stepping':<24}{'error':>9}{'peak err':>10}{'largest diff N*m':>18}{'substeps':>10}"
          f"{'wall ms':>9}{'RTF':>7}")
    rows = work_precision(base, repeats)
    for r in rows:
        print(f"{r.case:<34}{r.stepping:<24}{r.error_rel:>+9.2%}{r.peak_error_rel:>+10.2%}"
              f"{r.largest_difference_nm:>18.3f}{r.substeps:>10d}{r.wall_ms:>9.1f}{r.real_time_factor:>7.0f}")
    for case in dict.fromkeys(r.case for r in rows):
        fixed, controlled = cheapest_within(rows, case, False), cheapest_within(rows, case, True)
        if fixed and controlled:
            print(f"{case}: within {TARGET:.1%} the cheapest fixed step ({fixed.stepping}) takes {fixed.wall_ms:.1f} ms, "
                  f"the cheapest tolerance ({controlled.stepping}) {controlled.wall_ms:.1f} ms: "
                  f"x{controlled.wall_ms / fixed.wall_ms:.2f}")
        else:
            print(f"{case}: within {TARGET:.1%}: fixed {fixed.stepping if fixed else 'none'}, "
                  f"controlled {controlled.stepping if controlled else 'none'}")
    return [asdict(r) for r in rows]


def _print_accuracy_grid(base: Parameters) -> dict:
    from ..benchmarks.accuracy import TARGET, accuracy_grid, radau_check

    print(f"\naccuracy grid: bench loops at the default tolerance against a reference, 1/100 of it (within "
          f"{TARGET:.1%}?), and against 1/10 of it; with a Stribeck drop, means over cycles 2.. (cycles, their "
          "scatter and the difference's standard error) and the reference at 1/1000 of it, 1/100 against that "
          "('ref')")
    print(f"{'formulation':<12}{'rpm':>6}{'mu_s':>6}{'mu_k/mu_s':>10}{'area J':>9}{'area err':>10}{'peak err':>10}"
          f"{'diff N*m':>10}{'1/10: area':>12}{'diff N*m':>10}{'cycles':>7}{'scatter':>9}{'s.e.':>7}"
          f"{'substeps':>10}{'RTF':>6}")

    def each(g) -> None:
        print(f"{g.formulation:<12}{g.engine_speed_rpm:>6.0f}{g.mu_s:>6.2f}{g.mu_k_over_mu_s:>10.1f}{g.area_j:>9.3f}"
              f"{g.area_error_rel:>+10.3%}{g.peak_error_rel:>+10.3%}{g.largest_difference_nm:>10.3f}"
              f"{g.tenth_area_rel:>+12.3%}{g.tenth_largest_difference_nm:>10.3f}{g.cycles_averaged:>7d}"
              f"{g.area_scatter_rel:>9.2%}{g.area_standard_error_rel:>7.2%}{g.substeps:>10d}"
              f"{g.real_time_factor:>6.0f}{'' if g.within else '  outside'}"
              + (f"  ref 1/{1 / g.reference_scale:.0f}: 1/100 area {g.hundredth_area_rel:+.3%} peak "
                 f"{g.hundredth_peak_rel:+.3%}" if g.cycles_averaged > 1 else ""))
        sys.stdout.flush()

    points = accuracy_grid(base, each=each)
    print(f"accuracy grid: {sum(g.within for g in points)} of {len(points)} loops within {TARGET:.1%} "
          "on area and peak")
    print("\nagainst solve_ivp Radau at two tolerances (consistent formulation, 1000 rpm, default friction level):")
    checks = []
    for ratio in (1.0, 0.8):
        check = radau_check(base, "consistent", 1000.0, ratio)
        if check is None:
            print(f"mu_k/mu_s = {ratio:g}: Radau did not finish")
            continue
        checks.append(check.as_dict())
        for rtol, err, diff, wall in zip(check.rtols, check.kernel_area_error_rel, check.kernel_largest_difference_nm,
                                         check.radau_wall_s):
            print(f"mu_k/mu_s = {ratio:g}, Radau rtol {rtol:g} ({wall:.0f} s): kernel area {err:+.3%}, "
                  f"largest difference {diff:.3f} N*m")
        print(f"mu_k/mu_s = {ratio:g}: Radau against itself ({check.rtols[0]:g} -> {check.rtols[-1]:g}): area "
              f"{check.radau_area_change_rel:+.3%}, largest difference {check.radau_largest_change_nm:.3f} N*m")
        sys.stdout.flush()
    return {"grid": [g.as_dict() for g in points], "radau": checks}


def cmd_bench_scale(args: argparse.Namespace) -> int:
    from ..benchmarks import scale as scale_bench

    out = out_dir(args.out)
    results = {}
    if args.what in ("long", "both"):
        results["long_runs"] = scale_bench.long_runs(out, args.durations)
    if args.what in ("studies", "both"):
        results["studies"] = scale_bench.studies(out, args.study, args.worker_counts)
    write_json(out / "bench_scale.json", {**results, "software_version": __version__})
    print(f"wrote {out / 'bench_scale.json'}")
    return 0


def cmd_node_bench(args: argparse.Namespace) -> int:
    from ..ros import bench

    if args.lockstep and (args.record or args.rerun):
        raise ValueError("--lockstep measures the closed loop alone: not with --record or --rerun")
    if args.params_file is not None and (args.lockstep or args.record or args.rerun):
        raise ValueError("--params-file is taken by the plain node bench only (--lockstep, --record and --rerun "
                         "run config/default.yaml); --node-param KEY:=VALUE is taken by all")
    if args.lockstep:
        bench.lockstep_bench(args.duration or 5.0, json_path=args.json, node_params=tuple(args.node_param))
    elif args.record or args.rerun:
        bench.adapter_bench(args.duration or 60.0, record=args.record, rerun=args.rerun, json_path=args.json,
                            node_params=tuple(args.node_param))
    else:
        if args.params_file is not None:
            from ..model.parameters import load_parameters

            load_parameters(args.params_file)  # a bad file is refused here, naming the key, not in the node
        bench.run(args.duration or 60.0, args.publish_rate_hz, json_path=args.json, node_params=tuple(args.node_param),
                  params_file=args.params_file)
    return 0


def register(sub) -> None:
    """This family's commands on the ``clutch-damper`` parser."""
    bench = sub.add_parser("bench", help="real-time factor and accuracy against solve_ivp")
    add_model_options(bench, None)
    bench.add_argument("--elements-list", type=positive_int, nargs="+", default=[10, 20, 40])
    bench.add_argument("--speeds-rpm", type=nonnegative, nargs="+", default=[2354.0, 6000.0],
                       help="initial engine speeds; 2354 rpm is the paper's 40 km/h in 3rd")
    bench.add_argument("--duration", type=positive, default=0.2)
    bench.add_argument("--repeats", type=positive_int, default=3)
    bench.add_argument("--reference-rtol", type=positive, default=1e-8)
    bench.add_argument("--baseline-rtol", type=positive, default=1e-6)
    bench.add_argument("--no-baseline", action="store_true")
    bench.add_argument("--formulations", nargs="+", choices=["consistent", "paper"], default=["consistent", "paper"],
                       help="arc_spring.formulation values, each timed in this run (doc/model.md s6 against s1)")
    bench.add_argument("--no-work-precision", action="store_true",
                       help="skip the work-precision table (fixed steps against tolerances, 6000 rpm loop, paper run)")
    bench.add_argument("--accuracy-grid", action="store_true",
                       help="also the bench-loop grid: 4 speeds x 2 friction levels x 2 Stribeck drops x 2 "
                            "formulations, default tolerance against 1/100 (a Stribeck drop: 1/1000) and 1/10 of it, "
                            "and two loops against Radau (about 8 minutes)")
    bench.add_argument("--json", type=Path, default=None)
    bench.set_defaults(func=cmd_bench)

    bs = sub.add_parser("bench-scale", help="long runs (wall time, peak memory) and studies (per-case overhead, "
                                            "1 against 2 workers)")
    bs.add_argument("what", nargs="?", choices=("long", "studies", "both"), default="both")
    bs.add_argument("--durations", type=positive, nargs="+", default=[600.0, 3600.0],
                    help="simulated seconds of the drive cycle, each in its own process (and a 1 s baseline)")
    bs.add_argument("--study", default="paper_design", help="the study timed on 1 and on 2 workers")
    bs.add_argument("--worker-counts", type=positive_int, nargs="+", default=[1, 2])
    bs.add_argument("--out", type=Path, default=Path("out/bench_scale"))
    bs.set_defaults(func=cmd_bench_scale)

    nb = sub.add_parser("node-bench", help="the live ROS node measured from a separate subscriber process")
    nb.add_argument("--duration", type=positive, default=None,
                    help="measured wall seconds (default 60); with --lockstep, simulated seconds (default 5)")
    nb.add_argument("--publish-rate-hz", type=positive, default=1000.0)
    nb.add_argument("--json", type=Path, default=None)
    nb.add_argument("--record", action="store_true",
                    help="measure the recording instead: the node without and with it, bag size, replay timing")
    nb.add_argument("--params-file", type=Path, default=None, metavar="FILE",
                    help="the measured node's parameter file (default: the node's own, config/default.yaml), "
                         "e.g. config/dmf.yaml")
    nb.add_argument("--node-param", action="append", default=[], metavar="KEY:=VALUE",
                    help="a ROS parameter for the measured node, e.g. realtime_priority:=50")
    nb.add_argument("--rerun", action="store_true",
                    help="measure the Rerun view instead: the node without and with it (saving an .rrd)")
    nb.add_argument("--lockstep", action="store_true",
                    help="measure the closed loop in lockstep instead: periods 1 and 10 beside the free-running node")
    nb.set_defaults(func=cmd_node_bench)
