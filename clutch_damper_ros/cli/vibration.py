"""Torsional vibration: modes, Campbell diagram, engine-order isolation."""

from __future__ import annotations

import argparse
import time

import numpy as np

from ..model.parameters import ParameterError
from ..units import kmh_to_m_per_s
from .common import add_model_options, out_dir, parameters_from, write_json
from .numbers import finite, nonnegative, nonnegative_int, positive, positive_int


def _variants(args: argparse.Namespace) -> tuple[str, ...]:
    from ..analyses.linear import VARIANTS

    return VARIANTS if args.model == "both" else (("conventional",) if args.model == "conventional"
                                                  else VARIANTS[1:])


def _mode_row(mode) -> dict:
    return {"damped_frequency_hz": mode.damped_frequency_hz, "undamped_frequency_hz": mode.undamped_frequency_hz,
            "damping_ratio": mode.damping_ratio, "inertias": mode.inertias,
            "coils": [float(c) for c in mode.coils], "moves": mode.main_inertias}


def cmd_modes(args: argparse.Namespace) -> int:
    from ..analyses.linear import modes, operating_point, variant_parameters, vehicle_speed_for

    params = parameters_from(args)
    params.overall_ratio(args.gear)
    if args.engine_rpm is not None:
        if args.engine_rpm <= 0:
            raise ParameterError(f"--engine-rpm {args.engine_rpm:g}: must be > 0")
        speed = vehicle_speed_for(params, args.gear, args.engine_rpm)
    else:
        speed = kmh_to_m_per_s(args.vehicle_speed_kmh)
    out = out_dir(args.out)
    report = {"gear": args.gear, "vehicle_speed_m_per_s": speed, "mean_torque_nm": args.mean_torque, "variants": {}}
    for variant in _variants(args):
        point = operating_point(variant_parameters(params, variant), args.gear, speed, args.mean_torque)
        found = [m for m in modes(point) if m.damped_frequency_hz <= args.max_frequency_hz]
        report["engine_speed_rpm"] = point.engine_speed_rpm
        report["variants"][variant] = [_mode_row(m) for m in found]
        print(f"{variant}: gear {args.gear}, {point.engine_speed_rpm:.0f} rpm, {args.mean_torque:g} N*m")
        for m in found:
            print("  " + m.describe())
    report["clutch"] = _clutch_note(params)
    write_json(out / "modes.json", report)
    print(f"{report['clutch']}; wrote {out / 'modes.json'}")
    return 0


def _clutch_note(params) -> str:
    """What the analysis assumes of the clutch (model/clutch.py): it holds, whatever its capacity."""
    pump = " + ".join(s for s in params.driveline.pump_stages if s != params.driveline.clutch)
    line = params.driveline
    if line.clutch is None:
        return f"no clutch: the pump is {pump} as one inertia"
    if line.clutch_after_damper:  # model/block_clutch.py: the block's first two bodies joined
        joined = " + ".join(line.bodies[0].stages + line.bodies[1].stages)
        return f"the clutch locked throughout: {joined} as one inertia, whatever its capacity"
    return f"the clutch locked throughout: {pump} as one inertia, whatever its capacity"


def cmd_campbell(args: argparse.Namespace) -> int:
    from ..analyses.linear import campbell
    from ..visual.figures import campbell_figure, parameters_note

    params = parameters_from(args)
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
    out = out_dir(args.out)
    rpm = np.linspace(low, high, args.points)
    table, crossings = campbell(params, args.gear, rpm, args.orders, args.mean_torque, _variants(args))
    campbell_figure(rpm, table, args.orders, crossings, args.gear, args.mean_torque, out / "campbell.png",
                    parameters_note(params))
    write_json(out / "campbell.json", {
        "gear": args.gear, "mean_torque_nm": args.mean_torque, "orders": args.orders, "engine_speed_rpm": list(rpm),
        "modes_hz": {v: [[None if not np.isfinite(x) else float(x) for x in row] for row in f] for v, f in table.items()},
        "critical_speeds": [c.__dict__ for c in crossings], "clutch": _clutch_note(params)})
    print(_clutch_note(params))
    for c in crossings:
        print(f"{c.variant:>18}: mode {c.mode_index + 1} meets order {c.order:g} at {c.engine_speed_rpm:6.0f} rpm "
              f"({c.frequency_hz:.2f} Hz)")
    print(f"wrote {out / 'campbell.json'} and campbell.png in {out}")
    return 0


def cmd_isolation(args: argparse.Namespace) -> int:
    from ..analyses.isolation import isolation_sweep
    from ..visual.figures import isolation_figures

    params = parameters_from(args)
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
    out = out_dir(args.out)
    rpm = np.linspace(low, high, args.points)
    variants = ("discrete", "conventional") if args.model == "both" else (args.model,)
    started = time.perf_counter()
    if args.run_up is not None:
        from ..analyses.isolation import run_up
        from ..analyses.linear import variant_parameters

        if args.run_up <= 0:
            raise ParameterError(f"--run-up {args.run_up:g}: the rate must be > 0 rpm/s")
        sweep = {v: run_up(variant_parameters(params, "conventional") if v == "conventional" else
                           params.with_overrides({"damper.model": "discrete"}), args.gear, low, high,
                           args.mean_torque, args.run_up) for v in variants}
    else:
        sweep = isolation_sweep(params, args.gear, rpm, args.mean_torque, variants, linear=not args.no_linear)
    wall = time.perf_counter() - started
    figures = isolation_figures(sweep, params, args.gear, args.mean_torque, out)
    write_json(out / "isolation.json", {
        "gear": args.gear, "mean_torque_nm": args.mean_torque, "orders": orders, "amplitudes_nm": amplitudes,
        "elements": params.elements, "time_step_s": params["integrator.time_step_s"], "wall_time_s": wall,
        "method": f"run-up {args.run_up:g} rpm/s" if args.run_up is not None else "steady points",
        "clutch": _clutch_note(params),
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
        f" x {len(variants)} models ({_clutch_note(params)})"
    print(f"{what} in {wall:.1f} s; wrote {out / 'isolation.json'} and "
          f"{', '.join(f.name for f in figures)} in {out}")
    return 0


def register(sub) -> None:
    """This family's commands on the ``clutch-damper`` parser."""
    md = sub.add_parser("modes", help="linearise about a steady operating point: frequency, damping, shape")
    add_model_options(md, "out/modes")
    md.add_argument("--gear", type=nonnegative_int, default=3)
    md.add_argument("--vehicle-speed-kmh", type=positive, default=40.0)
    md.add_argument("--engine-rpm", type=positive, default=None, help="instead of --vehicle-speed-kmh")
    md.add_argument("--mean-torque", type=finite, default=100.0, help="N*m, balanced by a road resistance")
    md.add_argument("--model", choices=("both", "conventional", "discrete"), default="both",
                    help="conventional, the discrete model's sticking and sliding limits, or all three")
    md.add_argument("--max-frequency-hz", type=positive, default=300.0)
    md.set_defaults(func=cmd_modes)

    cb = sub.add_parser("campbell", help="mode frequencies against engine speed with engine orders: critical speeds")
    add_model_options(cb, "out/campbell")
    cb.add_argument("--gear", type=nonnegative_int, default=3)
    cb.add_argument("--rpm", type=positive, nargs=2, default=[1000.0, 6000.0], metavar=("LOW", "HIGH"))
    cb.add_argument("--points", type=positive_int, default=21)
    cb.add_argument("--orders", type=positive, nargs="+", default=[2.0, 4.0],
                    help="engine orders (2: a four-cylinder four-stroke's firing order)")
    cb.add_argument("--mean-torque", type=finite, default=50.0, help="N*m, balanced by a road resistance")
    cb.add_argument("--model", choices=("both", "conventional", "discrete"), default="both")
    cb.set_defaults(func=cmd_campbell)

    iso = sub.add_parser("isolation", help="engine-order isolation over a speed range: steady points, time domain "
                                           "and linear, both models")
    add_model_options(iso, "out/isolation")
    iso.add_argument("--orders", type=positive, nargs="+", default=None, help="default: engine.orders")
    iso.add_argument("--amplitudes-nm", type=nonnegative, nargs="+", default=None, help="default: engine.amplitudes_nm")
    iso.add_argument("--rpm", type=positive, nargs=2, default=[1000.0, 6000.0], metavar=("LOW", "HIGH"))
    iso.add_argument("--points", type=positive_int, default=26, help="steady engine speeds in the range")
    iso.add_argument("--gear", type=nonnegative_int, default=3)
    iso.add_argument("--mean-torque", type=finite, default=50.0, help="N*m, balanced by a road resistance")
    iso.add_argument("--model", choices=("both", "discrete", "conventional"), default="both")
    iso.add_argument("--no-linear", action="store_true", help="skip the linear frequency response")
    iso.add_argument("--run-up", type=positive, default=None, metavar="RPM_PER_S",
                     help="a slow run-up at this rate instead of steady points (order-tracked in 0.25 s windows)")
    iso.set_defaults(func=cmd_isolation)
