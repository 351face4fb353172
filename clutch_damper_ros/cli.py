"""The ``clutch-damper`` command: simulate, hysteresis, bench, node-bench, calibrate, replay, bag."""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

from . import __version__
from .control.controllers import LAWS, PROFILES
from .model.parameters import DEFAULT_CONFIG, ParameterError, Parameters, load_parameters
from .model.scenarios import bench_hysteresis, paper_step, rad_per_s_to_rpm, rpm_to_rad_per_s
from .model.runner import run_scenario
from .model.simulation import DivergenceError, Result, compile_kernel
from .recording.bag import BagError

CALIBRATION_KEY = "shaft.drive_damping_nms_per_rad"
CALIBRATION_TARGET_NM = 145.0


# --- shared plumbing ------------------------------------------------------------------------------
def _add_common(p: argparse.ArgumentParser, out_default: str | None) -> None:
    p.add_argument("--config", type=Path, default=None, help=f"parameter file (default {DEFAULT_CONFIG})")
    p.add_argument("--overlay", action="append", default=[], type=Path, metavar="FILE",
                   help="a partial parameter file laid over --config (repeatable), e.g. identify's fitted.yaml")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one parameter, e.g. --set friction.static_coefficient=0.08")
    p.add_argument("--elements", type=int, default=None, help="J, coil elements per spring")
    p.add_argument("--dt", type=float, default=None, help="integrator step in s")
    if out_default is not None:
        p.add_argument("--out", type=Path, default=Path(out_default), help="output folder")


def _parameters(args: argparse.Namespace, model: str | None = None) -> Parameters:
    from .model.parameters import apply_overlay

    params = load_parameters(args.config)
    for overlay in args.overlay:
        params = apply_overlay(params, overlay)
    if args.overrides:
        params = params.with_overrides(args.overrides)
    extra: dict[str, object] = {}
    if model is not None:
        extra["damper.model"] = model
    if args.elements is not None:
        extra["arc_spring.elements"] = args.elements
    if args.dt is not None:
        extra["integrator.time_step_s"] = args.dt
    return params.with_overrides(extra) if extra else params


def _progress(label: str) -> Callable[[float, float], None]:
    interactive = sys.stderr.isatty()
    state = {"next": 0.0}

    def report(done: float, total: float) -> None:
        fraction = done / total if total > 0 else 1.0
        if interactive:
            sys.stderr.write(f"\r[{label}] {done:7.3f} / {total:.3f} s simulated ({fraction:4.0%})")
            if fraction >= 1.0:
                sys.stderr.write("\n")
        elif fraction >= state["next"] or fraction >= 1.0:
            sys.stderr.write(f"[{label}] {done:.3f} / {total:.3f} s simulated\n")
            state["next"] = fraction + 0.25
        sys.stderr.flush()

    return report


def _write_json(path: Path, data: object) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n", encoding="utf-8")


def _out_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"--out {path}: cannot create the output folder: {exc.strerror}") from None
    return path


def _add_rerun(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rerun", default="off", metavar="MODE",
                   help="off | save (OUT/run.rrd) | serve (gRPC on loopback) | spawn | save+serve | save+spawn")
    p.add_argument("--rerun-port", type=int, default=9876, help="gRPC port for serve / spawn")


def _open_view(args: argparse.Namespace, rrd: Path, elements, roots=None, name: str = "clutch damper"):
    from .visual.rerun_view import RerunError, RerunView, parse_mode

    try:
        mode = parse_mode(args.rerun)
        if mode == "off":
            return None
        return RerunView(mode, elements, rrd, args.rerun_port, recording_name=name, roots=roots)
    except RerunError as exc:
        raise ParameterError(f"--rerun {args.rerun}: {exc}") from None


def _close_view(view) -> None:
    if view is None:
        return
    if view.url:
        try:  # the print inside: a Ctrl-C that lands while it flushes is the same Ctrl-C
            print(f"rerun: serving at {view.url} (Ctrl-C to stop)", flush=True)
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    view.close()
    if view.rrd_path is not None and "save" in view.mode:
        print(f"rerun: wrote {view.rrd_path}")


# --- simulate -------------------------------------------------------------------------------------
SCENARIOS = ("paper_step", "tip_in_tip_out", "profile")


def scenario_from_args(args: argparse.Namespace, params: Parameters):
    """--scenario NAME / --profile PATH (which implies --scenario profile)."""
    from .model.profiles import ProfileError
    from .model.scenarios import named

    name = "profile" if getattr(args, "profile", None) else args.scenario
    if name not in SCENARIOS:
        raise ParameterError(f"--scenario {name!r}: known scenarios are {', '.join(SCENARIOS)}")
    if name == "profile" and not args.profile:
        raise ParameterError("--scenario profile needs --profile PATH (a CSV or YAML profile, or a shipped one: "
                             "paper_tip_in, tip_in_tip_out, launch_1_2_3)")
    try:
        return named(params, name, args.duration, profile=args.profile)
    except ProfileError as exc:
        raise ParameterError(f"--profile: {exc}") from None


def run_summary(result: Result, stats: dict, first: dict, duration_s: float, residual_max_j: float,
                wall_s: float) -> dict:
    """summary.json: ``result`` is the run's last chunk (its last row is the end state)."""
    params = result.params
    input_work = float(result.ledger["input_work_j"][-1]) - first["ledger"]["input_work_j"]
    return {
        "scenario": result.scenario,
        "model": params["damper.model"],
        "formulation": params["arc_spring.formulation"],
        "elements": params.elements,
        "time_step_s": result.time_step_s,
        "duration_s": duration_s,
        "peak_damper_torque_nm": stats["peak_damper_torque_nm"],
        "peak_time_s": stats["peak_time_s"],
        "lowest_damper_torque_nm": stats["lowest_damper_torque_nm"],
        "lowest_time_s": stats["lowest_time_s"],
        "final_damper_torque_nm": float(result.damper_torque_pump_side_nm[-1]),
        "final_damper_torque_turbine_side_nm": float(result.damper_torque_turbine_side_nm[-1]),
        "engine_speed_rpm_initial": rad_per_s_to_rpm(first["engine_speed_rad_per_s"]),
        "engine_speed_rpm_final": rad_per_s_to_rpm(float(result.speeds_rad_per_s[-1, 0])),
        "vehicle_speed_kmh_initial": first["vehicle_speed_rad_per_s"] * params["vehicle.tyre_radius_m"] * 3.6,
        "vehicle_speed_kmh_final": float(result.speeds_rad_per_s[-1, 5]) * params["vehicle.tyre_radius_m"] * 3.6,
        "real_time_factor": duration_s / wall_s if wall_s > 0 else float("inf"),
        "energy": {name: float(values[-1]) for name, values in result.ledger.items()},
        "energy_residual_relative": residual_max_j / input_work if input_work else 0.0,
        "integrator": stats,
        "config": params.source,
        "software_version": __version__,
        "note": "parameters are plausible passenger-car values calibrated to the paper's 145 N*m (doc/parameters.md)",
    }


def simulate_streamed(params: Parameters, scenario, out: Path, record_interval_s: float, chunk_s: float = 10.0,
                      progress=None, each=None) -> tuple[dict, Result, list]:
    """Run ``scenario`` chunk by chunk: each chunk goes to OUT/run.parquet (and to ``each``) and
    is let go; returns summary.json's content, the figures' series (decimation.py) and the
    snapshots along the spring.  Memory stays flat however long the run."""
    from .model.runner import ScenarioRun
    from .recording.table import TableWriter
    from .visual.decimation import Decimator

    run = ScenarioRun(params, scenario, record_interval_s, chunk_s=chunk_s)
    started = time.perf_counter()
    decimator = Decimator(run.total_steps // run.record_every + 2)
    writer, first, last, residual = None, None, None, 0.0
    try:
        for chunk in run.chunks(progress):
            if first is None:
                first = {"ledger": {k: float(v[0]) for k, v in chunk.ledger.items()},
                         "engine_speed_rad_per_s": float(chunk.speeds_rad_per_s[0, 0]),
                         "vehicle_speed_rad_per_s": float(chunk.speeds_rad_per_s[0, 5])}
                writer = TableWriter(out / "run.parquet", chunk, scenario.name, replace=True)
            writer.write(chunk)
            if each is not None:
                each(chunk)
            decimator.add(chunk)
            residual = max(residual, float(np.max(np.abs(chunk.energy_residual_j(first["ledger"])))))
            last = chunk
    finally:
        if writer is not None:
            writer.close()
    wall = time.perf_counter() - started  # simulation, table, figures' series, view
    duration = run.total_steps * run.sim.time_step_s
    summary = run_summary(last, run.sim.statistics(), first, duration, residual, run.wall_time_s)
    summary["wall_time_s"] = wall
    summary["real_time_factor_with_output"] = duration / wall if wall > 0 else float("inf")
    summary["simulation_wall_time_s"] = run.wall_time_s
    summary["rows_written"] = writer.rows
    summary["output_interval_s"] = run.record_every * run.sim.time_step_s
    return summary, decimator.result(), decimator.snapshots()


def cmd_simulate(args: argparse.Namespace) -> int:
    from .recording.table import TableError
    from .visual.figures import elements_figure, speeds_figure, torque_figure

    params = _parameters(args, args.model)
    scenario = scenario_from_args(args, params)
    out = _out_dir(args.out)
    interval = args.record_interval if args.record_interval is not None else 1.0 / params["publish_rate_hz"]
    view = _open_view(args, out / "run.rrd", params.elements, name=f"simulate {scenario.name}")
    def frames_to_view(chunk: Result) -> None:
        from .visual.rerun_view import Frames

        view.log(Frames.from_result(chunk))

    try:
        summary, series, snapshots = simulate_streamed(params, scenario, out, interval, progress=_progress("simulate"),
                                                       each=frames_to_view if view is not None else None)
    except TableError as exc:
        raise ParameterError(str(exc)) from None
    _write_json(out / "summary.json", summary)
    long_run = series.time_s.size < summary["rows_written"]
    figures = [speeds_figure(series, out / "speeds.png"), torque_figure(series, out / "damper_torque.png"),
               elements_figure(series, out / "element_displacements.png", snapshots if long_run else None)]
    if view is not None:
        from .visual.rerun_view import StatusFrames

        ends = np.array([0.0, summary["duration_s"]])
        view.log_status(StatusFrames(ends, np.full(2, float(scenario.initial_gear)), np.full(2, np.nan), np.zeros(2),
                                     np.full(2, summary["real_time_factor"])))
    print(f"peak damper torque {summary['peak_damper_torque_nm']:.2f} N*m at {summary['peak_time_s']:.4f} s; "
          f"real-time factor {summary['real_time_factor']:.1f} ({summary['real_time_factor_with_output']:.1f} with "
          f"writing the table)")
    print(f"wrote {out / 'summary.json'}, run.parquet ({summary['rows_written']} rows) and "
          f"{', '.join(f.name for f in figures)} in {out}")
    if args.record:
        from .recording.offline import record_scenario

        bag = out / "bag"
        if bag.exists():
            raise ParameterError(f"--record: {bag} already exists; a bag is never overwritten (choose another --out)")
        # the bag's parameters name the scenario, so that `replay --resimulate` starts where this run did
        if scenario.profile is not None:
            named = {"scenario": "profile", "profile.path": str(Path(scenario.profile.path).resolve())}
        elif scenario.name == "tip_in_tip_out":
            named = {"scenario": "tip_in_tip_out", "tip_out.duration_s": scenario.duration_s}
        else:
            named = {"scenario": "paper_step", "paper_step.duration_s": scenario.duration_s}
        recorder = record_scenario(params.with_overrides(named), bag, scenario=scenario)
        print(f"recorded {recorder.writer.message_count} messages to the bag {bag}")
    _close_view(view)
    return 0


# --- hysteresis -----------------------------------------------------------------------------------
def run_loops(params: Parameters, models: list[str], speeds_rpm: list[float], amplitude: float | None,
              frequency: float | None, mean: float | None, cycles: int | None,
              each: Callable[[str, float, Result], None] | None = None) -> list[dict]:
    from .model.analysis import last_cycle, loop_figures

    loops = []
    for model in models:
        p = params.with_overrides({"damper.model": model})
        for rpm in speeds_rpm:
            scenario = bench_hysteresis(p, rpm_to_rad_per_s(rpm), amplitude, frequency, mean, cycles)
            result = run_scenario(p, scenario, progress=_progress(f"hysteresis {model} {rpm:.0f} rpm"))
            if each is not None:
                each(model, rpm, result)
            rows = last_cycle(result, scenario.bench.frequency_hz)
            figures = loop_figures(result.windup_rad[rows], result.damper_torque_pump_side_nm[rows],
                                   result.time_s[rows], scenario.bench.frequency_hz)
            loops.append({"model": model, "engine_speed_rpm": rpm, **figures.as_dict(),
                          "windup_rad": result.windup_rad[rows], "torque_nm": result.damper_torque_pump_side_nm[rows]})
    return loops


def cmd_hysteresis(args: argparse.Namespace) -> int:
    from .visual.figures import hysteresis_figure

    params = _parameters(args)
    models = [args.model] if args.model else ["discrete", "conventional"]
    out = _out_dir(args.out)
    roots = [f"{model}_{rpm:.0f}rpm" for model in models for rpm in args.engine_speed_rpm]
    elements = {f"{model}_{rpm:.0f}rpm": (params.elements if model == "discrete" else 0)
                for model in models for rpm in args.engine_speed_rpm}
    view = _open_view(args, out / "run.rrd", elements, roots=roots, name="hysteresis")

    def to_view(model: str, rpm: float, result: Result) -> None:
        if view is not None:
            from .visual.rerun_view import Frames

            view.log(Frames.from_result(result), root=f"{model}_{rpm:.0f}rpm")

    loops = run_loops(params, models, args.engine_speed_rpm, args.amplitude_rad, args.frequency_hz,
                      args.mean_windup_rad, args.cycles, each=to_view)
    table = [{k: v for k, v in loop.items() if k not in ("windup_rad", "torque_nm")} for loop in loops]
    _write_json(out / "hysteresis.json", {"loops": table, "elements": params["arc_spring.elements"],
                                          "time_step_s": params["integrator.time_step_s"], "config": params.source})
    hysteresis_figure(loops, out / "hysteresis.png")
    for row in table:
        print(f"{row['model']:>12} {row['engine_speed_rpm']:6.0f} rpm: loop area {row['loop_area_j']:7.3f} J, "
              f"shape {row['shape_ratio']:.3f}, k_eq {row['equivalent_stiffness_nm_per_rad']:7.1f} N*m/rad, "
              f"c_eq {row['equivalent_damping_nms_per_rad']:6.2f} N*m*s/rad")
    print(f"wrote {out / 'hysteresis.json'} and hysteresis.png in {out}")
    _close_view(view)
    return 0


# --- bench ----------------------------------------------------------------------------------------
def _timed_run(params: Parameters, scenario, repeats: int) -> Result:
    best = None
    for _ in range(repeats):
        result = run_scenario(params, scenario, record_interval_s=1e-3)
        if best is None or result.wall_time_s < best.wall_time_s:
            best = result
    return best


def cmd_bench(args: argparse.Namespace) -> int:
    from .model.reference import solve_reference

    base = _parameters(args)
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
    extra = {}
    if not args.no_work_precision:
        extra["work_precision"] = _print_work_precision(base, args.repeats)
    if args.accuracy_grid:
        extra["accuracy_grid"] = _print_accuracy_grid(base)
    print(f"bench wall time {time.perf_counter() - started:.1f} s; simulated {args.duration} s per case, "
          f"kernel best of {args.repeats}")
    if args.json:
        _write_json(args.json, {"rows": rows, "compile_time_s": compile_kernel_s, "duration_s": args.duration,
                                "software_version": __version__, **extra})
        print(f"wrote {args.json}")
    return 0


def _print_work_precision(base: Parameters, repeats: int) -> list[dict]:
    from dataclasses import asdict

    from .benchmarks.accuracy import TARGET, cheapest_within, work_precision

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
    from .benchmarks.accuracy import TARGET, accuracy_grid, radau_check

    print(f"\naccuracy grid: bench loops at the default tolerance against 1/100 of it (within {TARGET:.1%}?) "
          "and against 1/10 of it")
    print(f"{'formulation':<12}{'rpm':>6}{'mu_s':>6}{'mu_k/mu_s':>10}{'area J':>9}{'area err':>10}{'peak err':>10}"
          f"{'diff N*m':>10}{'1/10: area':>12}{'diff N*m':>10}{'substeps':>10}{'RTF':>6}")

    def each(g) -> None:
        print(f"{g.formulation:<12}{g.engine_speed_rpm:>6.0f}{g.mu_s:>6.2f}{g.mu_k_over_mu_s:>10.1f}{g.area_j:>9.3f}"
              f"{g.area_error_rel:>+10.3%}{g.peak_error_rel:>+10.3%}{g.largest_difference_nm:>10.3f}"
              f"{g.tenth_area_rel:>+12.3%}{g.tenth_largest_difference_nm:>10.3f}{g.substeps:>10d}"
              f"{g.real_time_factor:>6.0f}{'' if g.within else '  outside'}")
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


# --- calibrate ------------------------------------------------------------------------------------
def peak_for(params: Parameters, key: str, value: float, duration: float) -> float:
    p = params.with_overrides({key: value})
    return run_scenario(p, paper_step(p, duration), record_interval_s=1e-3).stats["peak_damper_torque_nm"]


def calibrate(params: Parameters, key: str, target: float, low: float, high: float, duration: float,
              tolerance_nm: float = 0.01) -> tuple[float, float, list[tuple[float, float]]]:
    """Bisection/secant (Brent) on ``key`` so that the paper run peaks at ``target``."""
    from scipy.optimize import brentq

    trail: list[tuple[float, float]] = []

    def miss(x: float) -> float:
        peak = peak_for(params, key, x, duration)
        trail.append((x, peak))
        print(f"  {key} = {x:.6g}: peak {peak:.3f} N*m", flush=True)
        return peak - target

    f_low, f_high = miss(low), miss(high)
    if f_low * f_high > 0:
        raise ParameterError(f"calibrate: the peak does not cross {target} N*m between {key} = {low} and {high}")
    value = brentq(miss, low, high, xtol=1e-3 * tolerance_nm)
    return value, peak_for(params, key, value, duration), trail


def write_yaml_value(path: Path, key: str, value: float) -> None:
    """Set ``key`` (dotted, below ros__parameters) in a ROS parameter YAML file, keeping comments."""
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    parts = key.split(".")
    stack: list[tuple[int, str]] = []
    for n, line in enumerate(lines):
        match = re.match(r"^(\s*)([A-Za-z_][\w]*):(.*)$", line.rstrip("\n"))
        if not match:
            continue
        indent, name, rest = len(match.group(1)), match.group(2), match.group(3)
        while stack and stack[-1][0] >= indent:
            stack.pop()
        path_names = [s for _, s in stack if s not in ("clutch_damper", "ros__parameters")] + [name]
        if path_names == parts:
            comment = ""
            if "#" in rest:
                body, comment = rest.split("#", 1)
                pad = len(body) - len(body.rstrip())
                comment = " " * max(pad, 1) + "#" + comment
            lines[n] = f"{match.group(1)}{name}: {value:.6g}{comment}\n"
            path.write_text("".join(lines), encoding="utf-8")
            return
        stack.append((indent, name))
    raise ParameterError(f"{path}: key '{key}' not found to write")


def cmd_calibrate(args: argparse.Namespace) -> int:
    params = _parameters(args)
    print(f"calibrating {args.key} in [{args.low}, {args.high}] for a {args.target_nm} N*m peak "
          f"({params['damper.model']} model, J = {params['arc_spring.elements']}, dt = {params['integrator.time_step_s']} s)")
    value, peak, trail = calibrate(params, args.key, args.target_nm, args.low, args.high, args.duration)
    print(f"{args.key} = {value:.6g} gives a peak of {peak:.3f} N*m ({len(trail)} runs)")
    if args.write:
        write_yaml_value(args.write, args.key, float(f"{value:.6g}"))
        print(f"wrote {args.key} = {value:.6g} into {args.write}")
    return 0


def cmd_bench_scale(args: argparse.Namespace) -> int:
    from . import scale_bench

    out = _out_dir(args.out)
    results = {}
    if args.what in ("long", "both"):
        results["long_runs"] = scale_bench.long_runs(out, args.durations)
    if args.what in ("studies", "both"):
        results["studies"] = scale_bench.studies(out, args.study, args.worker_counts)
    _write_json(out / "bench_scale.json", {**results, "software_version": __version__})
    print(f"wrote {out / 'bench_scale.json'}")
    return 0


def cmd_node_bench(args: argparse.Namespace) -> int:
    from .ros import bench

    if args.lockstep:
        bench.lockstep_bench(args.duration or 5.0, json_path=args.json)
    elif args.record or args.rerun:
        bench.adapter_bench(args.duration or 60.0, record=args.record, rerun=args.rerun, json_path=args.json)
    else:
        bench.run(args.duration or 60.0, args.publish_rate_hz, json_path=args.json, node_params=tuple(args.node_param))
    return 0


def cmd_closed_loop(args: argparse.Namespace) -> int:
    from .ros import closed_loop

    summary = closed_loop.run(_out_dir(args.out), args.controller, args.mode, args.period_ticks, args.duration,
                              args.profile, rerun=args.rerun_save)
    return 0 if summary["mode"] == "realtime" or summary["identical_to_in_process"] else 1


# --- modes and Campbell ---------------------------------------------------------------------------
def _variants(args: argparse.Namespace) -> tuple[str, ...]:
    from .model.linear import VARIANTS

    return VARIANTS if args.model == "both" else (("conventional",) if args.model == "conventional"
                                                  else VARIANTS[1:])


def _mode_row(mode) -> dict:
    return {"damped_frequency_hz": mode.damped_frequency_hz, "undamped_frequency_hz": mode.undamped_frequency_hz,
            "damping_ratio": mode.damping_ratio, "inertias": mode.inertias,
            "coils": [float(c) for c in mode.coils], "moves": mode.main_inertias}


def cmd_modes(args: argparse.Namespace) -> int:
    from .model.linear import modes, operating_point, variant_parameters, vehicle_speed_for

    params = _parameters(args)
    params.overall_ratio(args.gear)
    if args.engine_rpm is not None:
        if args.engine_rpm <= 0:
            raise ParameterError(f"--engine-rpm {args.engine_rpm:g}: must be > 0")
        speed = vehicle_speed_for(params, args.gear, args.engine_rpm)
    else:
        speed = args.vehicle_speed_kmh / 3.6
    out = _out_dir(args.out)
    report = {"gear": args.gear, "vehicle_speed_m_per_s": speed, "mean_torque_nm": args.mean_torque, "variants": {}}
    for variant in _variants(args):
        point = operating_point(variant_parameters(params, variant), args.gear, speed, args.mean_torque)
        found = [m for m in modes(point) if m.damped_frequency_hz <= args.max_frequency_hz]
        report["engine_speed_rpm"] = point.engine_speed_rpm
        report["variants"][variant] = [_mode_row(m) for m in found]
        print(f"{variant}: gear {args.gear}, {point.engine_speed_rpm:.0f} rpm, {args.mean_torque:g} N*m")
        for m in found:
            print("  " + m.describe())
    _write_json(out / "modes.json", report)
    print(f"wrote {out / 'modes.json'}")
    return 0


def cmd_campbell(args: argparse.Namespace) -> int:
    from .model.linear import campbell
    from .visual.figures import campbell_figure

    params = _parameters(args)
    params.overall_ratio(args.gear)
    if args.gear == 0:
        raise ParameterError("--gear 0: neutral ties no engine speed to the driveline; choose a gear")
    low, high = args.rpm
    if not 0 < low < high:
        raise ParameterError(f"--rpm {low:g} {high:g}: needs 0 < low < high")
    if args.points < 2:
        raise ParameterError(f"--points {args.points}: needs at least 2")
    if any(o <= 0 for o in args.orders):
        raise ParameterError(f"--orders {' '.join(f'{o:g}' for o in args.orders)}: engine orders must be > 0")
    out = _out_dir(args.out)
    rpm = np.linspace(low, high, args.points)
    table, crossings = campbell(params, args.gear, rpm, args.orders, args.mean_torque, _variants(args))
    campbell_figure(rpm, table, args.orders, crossings, args.gear, args.mean_torque, out / "campbell.png")
    _write_json(out / "campbell.json", {
        "gear": args.gear, "mean_torque_nm": args.mean_torque, "orders": args.orders, "engine_speed_rpm": list(rpm),
        "modes_hz": {v: [[None if not np.isfinite(x) else float(x) for x in row] for row in f] for v, f in table.items()},
        "critical_speeds": [c.__dict__ for c in crossings]})
    for c in crossings:
        print(f"{c.variant:>18}: mode {c.mode_index + 1} meets order {c.order:g} at {c.engine_speed_rpm:6.0f} rpm "
              f"({c.frequency_hz:.2f} Hz)")
    print(f"wrote {out / 'campbell.json'} and campbell.png in {out}")
    return 0


def cmd_isolation(args: argparse.Namespace) -> int:
    from .model.isolation import isolation_sweep
    from .visual.figures import isolation_figures

    params = _parameters(args)
    if args.gear == 0:
        raise ParameterError("--gear 0: neutral ties no engine speed to the driveline; choose a gear")
    params.overall_ratio(args.gear)
    low, high = args.rpm
    if not 0 < low < high:
        raise ParameterError(f"--rpm {low:g} {high:g}: needs 0 < low < high")
    if args.points < 2:
        raise ParameterError(f"--points {args.points}: needs at least 2")
    orders = args.orders if args.orders is not None else list(params["engine.orders"])
    if any(o <= 0 for o in orders):
        raise ParameterError(f"--orders {' '.join(f'{o:g}' for o in orders)}: engine orders must be > 0")
    amplitudes = args.amplitudes_nm
    if amplitudes is None:
        known = dict(zip(params["engine.orders"], params["engine.amplitudes_nm"]))
        missing = [o for o in orders if o not in known]
        if missing:
            raise ParameterError(f"--orders: no amplitude for order {missing[0]:g} in engine.amplitudes_nm; "
                                 f"give --amplitudes-nm")
        amplitudes = [known[o] for o in orders]
    if len(amplitudes) != len(orders) or any(a <= 0 for a in amplitudes):
        raise ParameterError("--amplitudes-nm: one amplitude > 0 per order")
    params = params.with_overrides({"engine.orders": orders, "engine.amplitudes_nm": amplitudes,
                                    "engine.phases_rad": [0.0] * len(orders)})
    out = _out_dir(args.out)
    rpm = np.linspace(low, high, args.points)
    variants = ("discrete", "conventional") if args.model == "both" else (args.model,)
    started = time.perf_counter()
    if args.run_up is not None:
        from .model.isolation import run_up
        from .model.linear import variant_parameters

        if args.run_up <= 0:
            raise ParameterError(f"--run-up {args.run_up:g}: the rate must be > 0 rpm/s")
        sweep = {v: run_up(variant_parameters(params, "conventional") if v == "conventional" else
                           params.with_overrides({"damper.model": "discrete"}), args.gear, low, high,
                           args.mean_torque, args.run_up) for v in variants}
    else:
        sweep = isolation_sweep(params, args.gear, rpm, args.mean_torque, variants, linear=not args.no_linear)
    wall = time.perf_counter() - started
    figures = isolation_figures(sweep, params, args.gear, args.mean_torque, out)
    _write_json(out / "isolation.json", {
        "gear": args.gear, "mean_torque_nm": args.mean_torque, "orders": orders, "amplitudes_nm": amplitudes,
        "elements": params.elements, "time_step_s": params["integrator.time_step_s"], "wall_time_s": wall,
        "method": f"run-up {args.run_up:g} rpm/s" if args.run_up is not None else "steady points",
        "models": {variant: [{"engine_speed_rpm": r.engine_speed_rpm,
                              "speed_amplitude_rad_per_s": r.speed_amplitude_rad_per_s,
                              "linear_speed_amplitude_rad_per_s": r.linear_speed_amplitude_rad_per_s,
                              "torque_amplitude_nm": r.torque_amplitude_nm,
                              "transmissibility": r.transmissibility(),
                              "transmissibility_linear": r.transmissibility(linear=True) if r.linear_speed_amplitude_rad_per_s else None}
                             for r in rows] for variant, rows in sweep.items()}})
    for variant, rows in sweep.items():
        for k, order in enumerate(orders):
            tr = [r.transmissibility()[k] for r in rows]
            i = int(np.nanargmax(tr))
            print(f"{variant:>12}, order {order:g}: transmissibility {min(tr):.4f} .. {max(tr):.4f}, "
                  f"highest at {rows[i].engine_speed_rpm:.0f} rpm")
    what = (f"a run-up at {args.run_up:g} rpm/s" if args.run_up is not None else f"{args.points} speeds") + \
        f" x {len(variants)} models"
    print(f"{what} in {wall:.1f} s; wrote {out / 'isolation.json'} and "
          f"{', '.join(f.name for f in figures)} in {out}")
    return 0


# --- identify ------------------------------------------------------------------------------------
def cmd_identify(args: argparse.Namespace) -> int:
    from .identification.fit import CONVENTIONAL_FIT, DEFAULT_FIT, FitError, fit, model_torque, overlay_yaml
    from .identification.loops import LoopError, read_loops
    from .model.analysis import loop_figures
    from .visual.figures import fit_figures

    params = _parameters(args)
    try:
        loops = read_loops(args.measured)
    except LoopError as exc:
        raise ParameterError(str(exc)) from None
    held = [l for l in loops if any(abs(l.engine_speed_rpm - r) <= 0.01 * r for r in args.hold_out)]
    missing = [r for r in args.hold_out if not any(abs(l.engine_speed_rpm - r) <= 0.01 * r for l in loops)]
    if missing:
        raise ParameterError(f"--hold-out {missing[0]:g}: no loop at that speed (loops at "
                             f"{', '.join(f'{l.engine_speed_rpm:.0f}' for l in loops)} rpm)")
    used = [l for l in loops if l not in held]
    if not used:
        raise ParameterError("--hold-out: every loop is held out; nothing is left to fit")
    out = _out_dir(args.out)
    keys = args.fit or list(DEFAULT_FIT)
    try:
        result = fit(params.with_overrides({"damper.model": "discrete"}), used, keys, residual=args.residual)
    except FitError as exc:
        raise ParameterError(str(exc)) from None
    report = {"discrete": result.as_dict(), "loops": [{"path": l.path, "engine_speed_rpm": l.engine_speed_rpm,
                                                       "cycles": l.cycles, "frequency_hz": l.frequency_hz,
                                                       "windup_fit_error_rad": l.windup_fit_error_rad,
                                                       "held_out": l in held} for l in loops]}
    print(f"discrete model, {len(keys)} parameters from {len(used)} loops: {result.evaluations} model runs of every "
          f"loop, {result.wall_time_s:.1f} s; {result.message}")
    for k in keys:
        band = result.range_95[k]
        print(f"  {k:<34} {result.start[k]:>11.5g} -> {result.values[k]:>11.5g}"
              + (f"  95 %: {band[0]:.5g} .. {band[1]:.5g}" if band is not None else "  not fixed by the data"))
    for k, v in result.tied.items():
        print(f"  {k:<34} {'':>11}    {v:>11.5g}  follows friction.static_coefficient (a flat Stribeck curve)")
    for group in result.unidentifiable:
        print(f"  the data cannot separate: {', '.join(group)}")
    fitted_params = params.with_overrides({"damper.model": "discrete", **result.values, **result.tied})
    torques = {"discrete, fitted": [model_torque(fitted_params, l) for l in loops]}
    if args.model == "both":
        conventional = fit(params.with_overrides({"damper.model": "conventional"}), used, list(CONVENTIONAL_FIT))
        report["conventional"] = conventional.as_dict()
        conv_params = params.with_overrides({"damper.model": "conventional", **conventional.values})
        torques["conventional, fitted"] = [model_torque(conv_params, l) for l in loops]
    for k, loop in enumerate(loops):
        rows = loop.last_cycle()
        measured = loop_figures(loop.windup_rad[rows], loop.torque_nm[rows], loop.time_s[rows], loop.frequency_hz)
        entry = report["loops"][k]
        entry["measured"] = measured.as_dict()
        for label, series in torques.items():
            model = loop_figures(loop.windup_rad[rows], series[k][rows], loop.time_s[rows], loop.frequency_hz)
            name = label.split(",")[0]
            entry[name] = {**model.as_dict(), "rms_nm": float(np.sqrt(np.mean((series[k] - loop.torque_nm) ** 2))),
                           "loop_area_error": model.loop_area_j / measured.loop_area_j - 1.0,
                           "stiffness_error": model.equivalent_stiffness_nm_per_rad
                           / measured.equivalent_stiffness_nm_per_rad - 1.0}
        tag = " (held out: predicted)" if loop in held else ""
        parts = [f"{name} RMS {entry[name]['rms_nm']:.3f} N*m, loop area {entry[name]['loop_area_error']:+.1%}, "
                 f"k_eq {entry[name]['stiffness_error']:+.1%}" for name in (label.split(",")[0] for label in torques)]
        print(f"  {loop.engine_speed_rpm:6.0f} rpm{tag}: " + "; ".join(parts))
    (out / "fitted.yaml").write_text(overlay_yaml(result), encoding="utf-8")
    _write_json(out / "fit.json", report)
    figures = fit_figures(loops, torques, out)
    print(f"wrote {out / 'fit.json'}, fitted.yaml (--overlay, or a second --params-file for the node) and "
          f"{', '.join(f.name for f in figures)} in {out}")
    return 0


# --- fmu -----------------------------------------------------------------------------------------
def cmd_fmu(args: argparse.Namespace) -> int:
    from .fmu.build import build_fmu

    params = _parameters(args)
    h = params["integrator.time_step_s"]
    if args.communication_step <= 0 or abs(args.communication_step / h - round(args.communication_step / h)) > 1e-9:
        raise ParameterError(f"--communication-step {args.communication_step:g}: not a whole number of integrator "
                             f"steps ({h:g} s)")
    out = _out_dir(args.out)
    path = build_fmu(params, out, args.communication_step, damper_only=args.damper_only, fmi_version=args.fmi)
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(path))
    what = "the damper alone, both flange speeds in" if args.damper_only else "the damper in its powertrain"
    print(f"wrote {path} (FMI {args.fmi}.0 co-simulation, {what}, J = {params.elements}); fmpy.validation: "
          + ("no problem" if not problems else "; ".join(problems)))
    if args.measure and not args.damper_only and args.fmi == 2:
        from .fmu.measure import real_time_factors

        for line in real_time_factors(path, params):
            print(line)
    return 0 if not problems else 1


# --- sweep ----------------------------------------------------------------------------------------
def cmd_sweep(args: argparse.Namespace) -> int:
    import pyarrow.parquet as pq

    from .studies.study import StudyError, load_study, resolve_study_path
    from .studies.sweep import RESULTS, print_summary, run_study
    from .visual.study_figures import design_figure, feasible_and_pareto, metric_figures

    try:
        study = load_study(resolve_study_path(args.study))
    except StudyError as exc:
        raise ParameterError(str(exc)) from None
    out = _out_dir(args.out)
    if args.workers < 1:
        raise ParameterError(f"--workers {args.workers}: must be >= 1")

    def say(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    try:
        summary = run_study(study, out, scheduler=args.scheduler, workers=args.workers, report=say)
    except KeyboardInterrupt:
        print(f"sweep interrupted; what finished is in {out / 'cases.jsonl'} and {out / RESULTS}; "
              f"run the same command again to go on", file=sys.stderr)
        return 130
    except OSError as exc:
        raise ParameterError(f"--scheduler {args.scheduler}: cannot reach the scheduler: {exc}") from None
    table = pq.read_table(str(out / RESULTS)).to_pydict()
    figures = metric_figures(table, study.varied, list(study.metrics), out / "figures")
    if study.design is not None:
        figures.append(design_figure(table, study.design, out / "design.png"))
        feasible, pareto = feasible_and_pareto(table, study.design)
        key, group = study.design["minimise"][0], study.design["group_by"]
        groups = sorted({table[group][i] for i in range(len(feasible))}) if group else [None]
        summary["lowest_feasible"] = []
        for value in groups:
            members = [i for i in np.flatnonzero(feasible) if group is None or table[group][i] == value]
            if members:
                i = min(members, key=lambda j: table[key][j])
                summary["lowest_feasible"].append({"case_id": table["case_id"][i], **{
                    k: table[k][i] for k in dict.fromkeys(study.varied + list(study.design["minimise"]))}})
            else:
                summary["lowest_feasible"].append({"case_id": None, **({group: value} if group else {})})
        summary["feasible"] = int(feasible.sum())
        summary["pareto"] = int(pareto.sum())
    _write_json(out / "summary.json", summary)
    print_summary(study, out, summary)
    if study.design is not None:
        print(f"  feasible {summary['feasible']}, on the Pareto front {summary['pareto']}; "
              f"lowest feasible {study.design['minimise'][0]}:")
        for best in summary["lowest_feasible"]:
            print("    " + (", ".join(f"{k} = {v:g}" for k, v in best.items() if k != "case_id") if best["case_id"]
                            else f"none feasible at {best}"))
    print(f"wrote {out / RESULTS}, summary.json and {len(figures)} figures in {out}")
    return 0


# --- bags -----------------------------------------------------------------------------------------
def cmd_replay(args: argparse.Namespace) -> int:
    from .recording import replay
    from .recording.bag import bag_info

    if not (args.info or args.resimulate or args.publish or args.rerun != "off"):
        raise ParameterError("replay: say what to do: --publish, --resimulate, --info and/or --rerun MODE")
    status = 0
    if args.info:
        print(bag_info(args.bag))
    if args.rerun != "off":
        from .visual.rerun_view import frames_from_bag

        frames, st, events, elements = frames_from_bag(args.bag)
        rrd = (args.out / "run.rrd") if args.out else args.bag.with_name(args.bag.name + ".rrd")
        view = _open_view(args, rrd, elements, name=f"replay {args.bag.name}")
        view.log(frames)
        view.log_status(st)
        for t, text in events:
            view.event(t, text)
        _close_view(view)
    if args.resimulate:
        result = replay.resimulate(args.bag)
        print(result.report())
        status = 0 if result.identical else 1
    if not args.publish:
        return status
    try:
        report = replay.publish(args.bag, rate=args.rate, loop=args.loop, topics=set(args.topics) if args.topics else None,
                                clock_hz=args.clock, start_delay_s=args.delay,
                                wait_for_subscribers_s=args.wait_for_subscribers)
    except KeyboardInterrupt:
        return 0
    print(report.report())
    return status


def cmd_bag(args: argparse.Namespace) -> int:
    from .recording.bag import bag_info, repair_bag

    if args.action == "info":
        print(bag_info(args.bag))
    else:
        for line in repair_bag(args.bag):
            print(line)
        print(f"wrote {args.bag / 'metadata.yaml'}")
    return 0


# --- entry point ----------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="clutch-damper", description=__doc__)
    parser.add_argument("--version", action="version", version=f"clutch_damper_ros {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    sim = sub.add_parser("simulate", help="run a scenario offline; summary.json and figures")
    _add_common(sim, "out/simulate")
    sim.add_argument("--scenario", default="paper_step",
                     help="paper_step (doc/model.md s5, experiment 1) | tip_in_tip_out (s6) | profile (with --profile)")
    sim.add_argument("--profile", default=None, metavar="PATH",
                     help="an input profile (CSV or YAML; doc/profiles.md), or a shipped one by name: "
                          "paper_tip_in, tip_in_tip_out, launch_1_2_3")
    sim.add_argument("--model", choices=("discrete", "conventional"), default=None)
    sim.add_argument("--duration", type=float, default=None,
                     help="simulated seconds (default: the scenario's, e.g. paper_step.duration_s)")
    sim.add_argument("--record-interval", type=float, default=None,
                     help="output interval in s (default: the node's publish interval, 1 / publish_rate_hz)")
    _add_rerun(sim)
    sim.add_argument("--record", action="store_true",
                     help="also write the run, tick by tick as the node publishes it, to the bag OUT/bag/")
    sim.set_defaults(func=cmd_simulate)

    rp = sub.add_parser("replay", help="a recorded bag: into ROS (--publish), through the model (--resimulate), --info")
    rp.add_argument("bag", type=Path)
    rp.add_argument("--publish", action="store_true", help="play the topics into ROS with their original timing")
    rp.add_argument("--resimulate", action="store_true", help="re-run the model on the recorded inputs and compare")
    rp.add_argument("--info", action="store_true", help="what `ros2 bag info` prints")
    _add_rerun(rp)
    rp.add_argument("--out", type=Path, default=None,
                    help="--rerun save: write OUT/run.rrd (default: BAG.rrd beside the bag)")
    rp.add_argument("--rate", type=float, default=1.0, help="--publish: time scale (2 = twice as fast)")
    rp.add_argument("--loop", action="store_true", help="--publish: play again and again until interrupted")
    rp.add_argument("--topics", nargs="+", default=None, help="--publish: only these topics")
    rp.add_argument("--clock", type=float, nargs="?", const=100.0, default=0.0, metavar="HZ",
                    help="--publish: publish /clock from the bag time at HZ (default 100)")
    rp.add_argument("--delay", type=float, default=1.0, help="--publish: seconds to wait for discovery first")
    rp.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                    help="--publish: then wait up to S seconds until every played topic has a subscriber")
    rp.set_defaults(func=cmd_replay)

    bag = sub.add_parser("bag", help="bag tools: info, repair (a bag cut short by a crash or a full disk)")
    bag.add_argument("action", choices=("info", "repair"))
    bag.add_argument("bag", type=Path)
    bag.set_defaults(func=cmd_bag)

    hyst = sub.add_parser("hysteresis", help="test-bench loops for both models (Figs. 9-10)")
    _add_common(hyst, "out/hysteresis")
    hyst.add_argument("--model", choices=("discrete", "conventional"), default=None, help="default: both")
    hyst.add_argument("--engine-speed-rpm", type=float, nargs="+", default=[1000.0, 2000.0, 4000.0])
    hyst.add_argument("--amplitude-rad", type=float, default=None)
    hyst.add_argument("--frequency-hz", type=float, default=None)
    hyst.add_argument("--mean-windup-rad", type=float, default=None)
    hyst.add_argument("--cycles", type=int, default=None)
    _add_rerun(hyst)
    hyst.set_defaults(func=cmd_hysteresis)

    bench = sub.add_parser("bench", help="real-time factor and accuracy against solve_ivp")
    _add_common(bench, None)
    bench.add_argument("--elements-list", type=int, nargs="+", default=[10, 20, 40])
    bench.add_argument("--speeds-rpm", type=float, nargs="+", default=[2354.0, 6000.0],
                       help="initial engine speeds; 2354 rpm is the paper's 40 km/h in 3rd")
    bench.add_argument("--duration", type=float, default=0.2)
    bench.add_argument("--repeats", type=int, default=3)
    bench.add_argument("--reference-rtol", type=float, default=1e-8)
    bench.add_argument("--baseline-rtol", type=float, default=1e-6)
    bench.add_argument("--no-baseline", action="store_true")
    bench.add_argument("--formulations", nargs="+", choices=["consistent", "paper"], default=["consistent", "paper"],
                       help="arc_spring.formulation values, each timed in this run (doc/model.md s6 against s1)")
    bench.add_argument("--no-work-precision", action="store_true",
                       help="skip the work-precision table (fixed steps against tolerances, 6000 rpm loop, paper run)")
    bench.add_argument("--accuracy-grid", action="store_true",
                       help="also the bench-loop grid: 4 speeds x 2 friction levels x 2 Stribeck drops x 2 formulations, "
                            "default tolerance against 1/100 and 1/10 of it, and two loops against Radau (about 5 minutes)")
    bench.add_argument("--json", type=Path, default=None)
    bench.set_defaults(func=cmd_bench)

    bs = sub.add_parser("bench-scale", help="long runs (wall time, peak memory) and studies (per-case overhead, "
                                            "1 against 2 workers)")
    bs.add_argument("what", nargs="?", choices=("long", "studies", "both"), default="both")
    bs.add_argument("--durations", type=float, nargs="+", default=[600.0, 3600.0],
                    help="simulated seconds of the drive cycle, each in its own process (and a 1 s baseline)")
    bs.add_argument("--study", default="paper_design", help="the study timed on 1 and on 2 workers")
    bs.add_argument("--worker-counts", type=int, nargs="+", default=[1, 2])
    bs.add_argument("--out", type=Path, default=Path("out/bench_scale"))
    bs.set_defaults(func=cmd_bench_scale)

    nb = sub.add_parser("node-bench", help="the live ROS node measured from a separate subscriber process")
    nb.add_argument("--duration", type=float, default=None,
                    help="measured wall seconds (default 60); with --lockstep, simulated seconds (default 5)")
    nb.add_argument("--publish-rate-hz", type=float, default=1000.0)
    nb.add_argument("--json", type=Path, default=None)
    nb.add_argument("--record", action="store_true",
                    help="measure the recording instead: the node without and with it, bag size, replay timing")
    nb.add_argument("--node-param", action="append", default=[], metavar="KEY:=VALUE",
                    help="a ROS parameter for the measured node, e.g. realtime_priority:=50")
    nb.add_argument("--rerun", action="store_true",
                    help="measure the Rerun view instead: the node without and with it (saving an .rrd)")
    nb.add_argument("--lockstep", action="store_true",
                    help="measure the closed loop in lockstep instead: periods 1 and 10 beside the free-running node")
    nb.set_defaults(func=cmd_node_bench)

    cl = sub.add_parser("closed-loop", help="damper_node and driveline_controller as two processes: bag, "
                                            "summary.json, open/closed-loop figure")
    cl.add_argument("--controller", default="anti_jerk", choices=LAWS)
    cl.add_argument("--mode", default="lockstep", choices=("lockstep", "realtime"))
    cl.add_argument("--period-ticks", type=int, default=1, help="controller period in 1 ms ticks")
    cl.add_argument("--duration", type=float, default=0.6, help="simulated seconds")
    cl.add_argument("--profile", default="tip_in", choices=PROFILES)
    cl.add_argument("--out", type=Path, default=Path("out/closed_loop"))
    cl.add_argument("--rerun-save", action="store_true",
                    help="also OUT/closed_loop.rrd: open and closed loop on the same axes, and the closed loop's view")
    cl.set_defaults(func=cmd_closed_loop)

    md = sub.add_parser("modes", help="linearise about a steady operating point: frequency, damping, shape")
    _add_common(md, "out/modes")
    md.add_argument("--gear", type=int, default=3)
    md.add_argument("--vehicle-speed-kmh", type=float, default=40.0)
    md.add_argument("--engine-rpm", type=float, default=None, help="instead of --vehicle-speed-kmh")
    md.add_argument("--mean-torque", type=float, default=100.0, help="N*m, balanced by a road resistance")
    md.add_argument("--model", choices=("both", "conventional", "discrete"), default="both",
                    help="conventional, the discrete model's sticking and sliding limits, or all three")
    md.add_argument("--max-frequency-hz", type=float, default=300.0)
    md.set_defaults(func=cmd_modes)

    cb = sub.add_parser("campbell", help="mode frequencies against engine speed with engine orders: critical speeds")
    _add_common(cb, "out/campbell")
    cb.add_argument("--gear", type=int, default=3)
    cb.add_argument("--rpm", type=float, nargs=2, default=[1000.0, 6000.0], metavar=("LOW", "HIGH"))
    cb.add_argument("--points", type=int, default=21)
    cb.add_argument("--orders", type=float, nargs="+", default=[2.0, 4.0],
                    help="engine orders (2: a four-cylinder four-stroke's firing order)")
    cb.add_argument("--mean-torque", type=float, default=50.0, help="N*m, balanced by a road resistance")
    cb.add_argument("--model", choices=("both", "conventional", "discrete"), default="both")
    cb.set_defaults(func=cmd_campbell)

    iso = sub.add_parser("isolation", help="engine-order isolation over a speed range: steady points, time domain "
                                           "and linear, both models")
    _add_common(iso, "out/isolation")
    iso.add_argument("--orders", type=float, nargs="+", default=None, help="default: engine.orders")
    iso.add_argument("--amplitudes-nm", type=float, nargs="+", default=None, help="default: engine.amplitudes_nm")
    iso.add_argument("--rpm", type=float, nargs=2, default=[1000.0, 6000.0], metavar=("LOW", "HIGH"))
    iso.add_argument("--points", type=int, default=26, help="steady engine speeds in the range")
    iso.add_argument("--gear", type=int, default=3)
    iso.add_argument("--mean-torque", type=float, default=50.0, help="N*m, balanced by a road resistance")
    iso.add_argument("--model", choices=("both", "discrete", "conventional"), default="both")
    iso.add_argument("--no-linear", action="store_true", help="skip the linear frequency response")
    iso.add_argument("--run-up", type=float, default=None, metavar="RPM_PER_S",
                     help="a slow run-up at this rate instead of steady points (order-tracked in 0.25 s windows)")
    iso.set_defaults(func=cmd_isolation)

    idn = sub.add_parser("identify", help="fit the damper to measured hysteresis loops, with 95 %% intervals")
    _add_common(idn, "out/identify")
    idn.add_argument("measured", type=Path, help="a loop CSV file, or a folder of them (doc/identification.md)")
    idn.add_argument("--fit", nargs="+", default=None, metavar="KEY",
                     help="parameters to fit (default: friction.static_coefficient, arc_spring.rate_n_per_m, "
                          "arc_spring.mass_kg, friction.stiffness_per_m, arc_spring.damping_ns_per_m)")
    idn.add_argument("--hold-out", type=float, nargs="+", default=[], metavar="RPM",
                     help="loops at these speeds are not fitted, only predicted")
    idn.add_argument("--residual", choices=("binned", "samples"), default="binned",
                     help="the torque mismatch fitted: cycle-averaged in phase bins, or sample by sample")
    idn.add_argument("--model", choices=("discrete", "both"), default="both",
                     help="both: also fit the conventional model to the same loops, to compare")
    idn.set_defaults(func=cmd_identify)

    fm = sub.add_parser("fmu", help="an FMI 2.0 co-simulation FMU of the damper in its powertrain (pythonfmu)")
    _add_common(fm, "out/fmu")
    fm.add_argument("--communication-step", type=float, default=1e-3,
                    help="s; a whole number of integrator steps (the FMU's parameter communication_step_s)")
    fm.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version: 2 (pythonfmu) or 3 (pythonfmu3)")
    fm.add_argument("--damper-only", action="store_true",
                    help="the arc springs alone: pump and turbine speeds in, both damper torques out")
    fm.add_argument("--measure", action="store_true",
                    help="also: the paper tip-in in fmpy at 1 ms and 10 ms steps, against the kernel, with real-time factors")
    fm.set_defaults(func=cmd_fmu)

    sw = sub.add_parser("sweep", help="a design study on Dask: STUDY.yaml's cases, results.parquet and figures")
    sw.add_argument("study", help="a study file, or a shipped one by name: paper_design, uneven_compression")
    sw.add_argument("--out", type=Path, default=Path("out/sweep"),
                    help="output folder; a rerun with the same folder skips the finished cases")
    sw.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                    help="an existing Dask scheduler (dask scheduler / dask worker); default: a LocalCluster")
    sw.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (default 2)")
    sw.set_defaults(func=cmd_sweep)

    cal = sub.add_parser("calibrate", help="fit one parameter so the paper run peaks at 145 N*m")
    _add_common(cal, None)
    cal.add_argument("--key", default=CALIBRATION_KEY)
    cal.add_argument("--target-nm", type=float, default=CALIBRATION_TARGET_NM)
    cal.add_argument("--low", type=float, default=20.0)
    cal.add_argument("--high", type=float, default=400.0)
    cal.add_argument("--duration", type=float, default=0.4)
    cal.add_argument("--write", type=Path, default=None, help="write the value into this parameter file")
    cal.set_defaults(func=cmd_calibrate)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except ParameterError as exc:
        print(f"clutch-damper: error: {exc}", file=sys.stderr)
        return 2
    except (ValueError, DivergenceError, BagError) as exc:
        print(f"clutch-damper: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
