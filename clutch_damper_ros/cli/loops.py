"""The test bench: hysteresis loops, identification from measured loops, calibration."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..model.nested_springs import CoilLayout
from ..model.parameters import ParameterError
from ..model.simulation import Result
from ..analyses.calibration import CALIBRATION_KEY, CALIBRATION_TARGET_NM, calibrate, write_yaml_value
from ..analyses.loops import run_loops
from .common import (add_model_options, add_rerun_option, close_view, open_view, out_dir, parameters_from,
                     progress_printer, write_json)
from .numbers import finite, nonnegative, positive, positive_int


def cmd_hysteresis(args: argparse.Namespace) -> int:
    from ..visual.figures import hysteresis_figure

    params = parameters_from(args)
    models = [args.model] if args.model else ["discrete", "conventional"]
    out = out_dir(args.out)
    roots = [f"{model}_{rpm:.0f}rpm" for model in models for rpm in args.engine_speed_rpm]
    elements = {f"{model}_{rpm:.0f}rpm": (CoilLayout.of(params) if model == "discrete" else 0)
                for model in models for rpm in args.engine_speed_rpm}
    view = open_view(args, out / "run.rrd", elements, roots=roots, name="hysteresis")

    def to_view(model: str, rpm: float, result: Result) -> None:
        if view is not None:
            from ..visual.rerun_view import Frames

            view.log(Frames.from_result(result), root=f"{model}_{rpm:.0f}rpm")

    loops = run_loops(params, models, args.engine_speed_rpm, args.amplitude_rad, args.frequency_hz,
                      args.mean_windup_rad, args.cycles, each=to_view, progress=progress_printer)
    table = [{k: v for k, v in loop.items() if k not in ("windup_rad", "torque_nm")} for loop in loops]
    write_json(out / "hysteresis.json", {"loops": table, "elements": params["arc_spring.elements"],
                                          "time_step_s": params["integrator.time_step_s"], "config": params.source})
    hysteresis_figure(loops, out / "hysteresis.png")
    for row in table:
        print(f"{row['model']:>12} {row['engine_speed_rpm']:6.0f} rpm: loop area {row['loop_area_j']:7.3f} J, "
              f"shape {row['shape_ratio']:.3f}, k_eq {row['equivalent_stiffness_nm_per_rad']:7.1f} N*m/rad, "
              f"c_eq {row['equivalent_damping_nms_per_rad']:6.2f} N*m*s/rad")
    print(f"wrote {out / 'hysteresis.json'} and hysteresis.png in {out}")
    close_view(view)
    return 0


def cmd_identify(args: argparse.Namespace) -> int:
    from ..identification.fit import CONVENTIONAL_FIT, DEFAULT_FIT, FitError, fit, model_torque, overlay_yaml
    from ..identification.loops import LoopError, read_loops
    from ..analyses.measures import loop_figures
    from ..visual.figures import fit_figures

    params = parameters_from(args)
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
    out = out_dir(args.out)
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
    write_json(out / "fit.json", report)
    figures = fit_figures(loops, torques, out)
    print(f"wrote {out / 'fit.json'}, fitted.yaml (--overlay, or a second --params-file for the node) and "
          f"{', '.join(f.name for f in figures)} in {out}")
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    params = parameters_from(args)
    print(f"calibrating {args.key} in [{args.low}, {args.high}] for a {args.target_nm} N*m peak "
          f"({params['damper.model']} model, J = {params['arc_spring.elements']}, dt = {params['integrator.time_step_s']} s)")
    value, peak, trail = calibrate(params, args.key, args.target_nm, args.low, args.high, args.duration)
    print(f"{args.key} = {value:.6g} gives a peak of {peak:.3f} N*m ({len(trail)} runs)")
    if args.write:
        write_yaml_value(args.write, args.key, float(f"{value:.6g}"))
        print(f"wrote {args.key} = {value:.6g} into {args.write}")
    return 0


def register(sub) -> None:
    """This family's commands on the ``clutch-damper`` parser."""
    hyst = sub.add_parser("hysteresis", help="test-bench loops for both models (Figs. 9-10)")
    add_model_options(hyst, "out/hysteresis")
    hyst.add_argument("--model", choices=("discrete", "conventional"), default=None, help="default: both")
    hyst.add_argument("--engine-speed-rpm", type=nonnegative, nargs="+", default=[1000.0, 2000.0, 4000.0])
    hyst.add_argument("--amplitude-rad", type=positive, default=None,
                      help="the stroke's half amplitude (default: bench.amplitude_rad of --config)")
    hyst.add_argument("--frequency-hz", type=positive, default=None, help="default: bench.frequency_hz of --config")
    hyst.add_argument("--mean-windup-rad", type=finite, default=None, help="default: bench.mean_windup_rad of --config")
    hyst.add_argument("--cycles", type=positive_int, default=None,
                      help="the last one is measured (default: bench.cycles of --config)")
    add_rerun_option(hyst)
    hyst.set_defaults(func=cmd_hysteresis)

    idn = sub.add_parser("identify", help="fit the damper to measured hysteresis loops, with 95 %% intervals")
    add_model_options(idn, "out/identify")
    idn.add_argument("measured", type=Path, help="a loop CSV file, or a folder of them (doc/identification.md)")
    idn.add_argument("--fit", nargs="+", default=None, metavar="KEY",
                     help="parameters to fit (default: friction.static_coefficient, arc_spring.rate_n_per_m, "
                          "arc_spring.mass_kg, friction.stiffness_per_m, arc_spring.damping_ns_per_m)")
    idn.add_argument("--hold-out", type=positive, nargs="+", default=[], metavar="RPM",
                     help="loops at these speeds are not fitted, only predicted")
    idn.add_argument("--residual", choices=("binned", "samples"), default="binned",
                     help="the torque mismatch fitted: cycle-averaged in phase bins, or sample by sample")
    idn.add_argument("--model", choices=("discrete", "both"), default="both",
                     help="both: also fit the conventional model to the same loops, to compare")
    idn.set_defaults(func=cmd_identify)

    cal = sub.add_parser("calibrate", help="fit one parameter so the paper run peaks at 145 N*m")
    add_model_options(cal, None)
    cal.add_argument("--key", default=CALIBRATION_KEY)
    cal.add_argument("--target-nm", type=positive, default=CALIBRATION_TARGET_NM)
    cal.add_argument("--low", type=positive, default=20.0)
    cal.add_argument("--high", type=positive, default=400.0)
    cal.add_argument("--duration", type=positive, default=0.4)
    cal.add_argument("--write", type=Path, default=None, help="write the value into this parameter file")
    cal.set_defaults(func=cmd_calibrate)
