"""The node and the driveline controller in closed loop: closed-loop."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..control.controllers import LAWS, PROFILES
from .common import out_dir


def cmd_closed_loop(args: argparse.Namespace) -> int:
    from ..ros import closed_loop

    summary = closed_loop.run(out_dir(args.out), args.controller, args.mode, args.period_ticks, args.duration,
                              args.profile, rerun=args.rerun_save)
    return 0 if summary["mode"] == "realtime" or summary["identical_to_in_process"] else 1


def register(sub) -> None:
    """This family's commands on the ``clutch-damper`` parser."""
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
