"""The node and the driveline controller in closed loop: closed-loop."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..control.controllers import LAWS, PROFILES
from .common import add_model_options, out_dir, parameters_from
from .numbers import positive, positive_int


def cmd_closed_loop(args: argparse.Namespace) -> int:
    from ..ros import closed_loop

    summary = closed_loop.run(out_dir(args.out), args.controller, args.mode, args.period_ticks, args.duration,
                              args.profile, rerun=args.rerun_save, schedule_file=args.schedule)
    return 0 if summary["mode"] == "realtime" or summary["identical_to_in_process"] else 1


def cmd_design_controller(args: argparse.Namespace) -> int:
    from ..control.design_report import write_design

    params = parameters_from(args)
    out = out_dir(args.out)
    report = write_design(params, args.gears, args.period_ticks, out, figure=not args.no_figure,
                          measurements=tuple(args.measure), engine_torque_weight=args.engine_torque_weight,
                          reference_time_constant_s=args.reference_time_constant, limit=args.limit,
                          cutoff_hz=args.cutoff_hz)
    for gear, g in report["gears"].items():
        d, a = g["designed"], g["anti_jerk"]
        print(f"gear {gear}: {g['states_kept']} states, closed loop {design_poles(g['closed_loop_poles_hz_zeta'])}; "
              f"tip-in peak {d['peak_damper_torque_nm']:.2f} N*m, 90 % after {d['time_to_90_percent_s']:.3f} s, "
              f"residual {d['residual_peak_to_peak_nm']:.2f} N*m (anti-jerk {a['peak_damper_torque_nm']:.2f} / "
              f"{a['time_to_90_percent_s']:.3f} / {a['residual_peak_to_peak_nm']:.2f}); linear prediction "
              f"{'within' if g['agreement']['within'] else 'NOT within'} 10 %")
    print(f"wrote {out / 'schedule.json'} (closed-loop --controller designed --schedule), report.md, report.json"
          + ("" if args.no_figure else ", step_responses.png"))
    return 0


def design_poles(poles) -> str:
    return ", ".join(f"{f:.2f} Hz zeta {z:.2f}" for f, z in poles if f > 0.5)


def register(sub) -> None:
    """This family's commands on the ``clutch-damper`` parser."""
    cl = sub.add_parser("closed-loop", help="damper_node and driveline_controller as two processes: bag, "
                                            "summary.json, open/closed-loop figure")
    cl.add_argument("--controller", default="anti_jerk", choices=LAWS)
    cl.add_argument("--mode", default="lockstep", choices=("lockstep", "realtime"))
    cl.add_argument("--period-ticks", type=positive_int, default=1, help="controller period in 1 ms ticks")
    cl.add_argument("--duration", type=positive, default=0.6, help="simulated seconds")
    cl.add_argument("--profile", default="tip_in", choices=PROFILES)
    cl.add_argument("--schedule", type=Path, default=None,
                    help="--controller designed: the gain schedule (DIR/schedule.json of design-controller)")
    cl.add_argument("--out", type=Path, default=Path("out/closed_loop"))
    cl.add_argument("--rerun-save", action="store_true",
                    help="also OUT/closed_loop.rrd: open and closed loop on the same axes, and the closed loop's view")
    cl.set_defaults(func=cmd_closed_loop)

    from ..control.design import DEFAULT_ENGINE_TORQUE_WEIGHT, DEFAULT_REFERENCE_TIME_CONSTANT_S
    from ..control.plant import DEFAULT_CUTOFF_HZ, DEFAULT_MEASUREMENTS, LIMITS, MEASUREMENTS

    dc = sub.add_parser("design-controller", help="controllers designed from the linearised plant, one per gear: "
                                                  "schedule.json, report.md, step_responses.png")
    add_model_options(dc, "out/design")
    dc.add_argument("--gears", type=positive_int, nargs="+", default=[1, 2, 3, 4, 5])
    dc.add_argument("--period-ticks", type=positive_int, default=1, help="controller period in 1 ms ticks")
    dc.add_argument("--measure", nargs="+", default=list(DEFAULT_MEASUREMENTS), choices=MEASUREMENTS,
                    help="the speeds the observer reads (default: engine wheels, what an ECU measures)")
    dc.add_argument("--engine-torque-weight", type=positive, default=DEFAULT_ENGINE_TORQUE_WEIGHT,
                    help="r of the LQR: cost (T_1 - T_1*)^2 + r (T_e - T_e*)^2, N*m")
    dc.add_argument("--reference-time-constant", type=positive, default=DEFAULT_REFERENCE_TIME_CONSTANT_S,
                    help="s, the first-order filter the demand goes through")
    dc.add_argument("--limit", default="sliding", choices=LIMITS,
                    help="linearise with the coils sliding (no friction stiffness) or sticking on their bristles")
    dc.add_argument("--cutoff-hz", type=positive, default=DEFAULT_CUTOFF_HZ, help="keep the modes below this")
    dc.add_argument("--no-figure", action="store_true")
    dc.set_defaults(func=cmd_design_controller)
