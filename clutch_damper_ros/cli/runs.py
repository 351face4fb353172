"""Runs and bags: simulate, replay, bag."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..model.nested_springs import CoilLayout
from ..model.parameters import ParameterError
from ..model.simulation import Result
from ..recording.bag import BagError
from ..analyses.run import simulate_streamed
from .common import (OutputError, add_model_options, add_rerun_option, close_view, open_view, out_dir, parameters_from,
                     progress_printer, scenario_from_args, write_json)
from .numbers import nonnegative, positive


def cmd_simulate(args: argparse.Namespace) -> int:
    from ..recording.table import TableError
    from ..visual.figures import clutch_figure, elements_figure, speeds_figure, torque_figure

    params = parameters_from(args, args.model)
    scenario = scenario_from_args(args, params)
    out = out_dir(args.out)
    interval = args.record_interval if args.record_interval is not None else 1.0 / params["publish_rate_hz"]
    view = open_view(args, out / "run.rrd", CoilLayout.of(params), name=f"simulate {scenario.name}")
    def frames_to_view(chunk: Result) -> None:
        from ..visual.rerun_view import Frames

        view.log(Frames.from_result(chunk))

    try:
        summary, series, snapshots = simulate_streamed(params, scenario, out, interval, progress=progress_printer("simulate"),
                                                       each=frames_to_view if view is not None else None)
    except TableError as exc:
        raise OutputError(str(exc)) from None
    write_json(out / "summary.json", summary)
    long_run = series.time_s.size < summary["rows_written"]
    figures = [speeds_figure(series, out / "speeds.png"), torque_figure(series, out / "damper_torque.png"),
               elements_figure(series, out / "element_displacements.png", snapshots if long_run else None)]
    clutch = summary.get("clutch")
    if clutch is not None and (clutch["locks_s"] or clutch["unlocks_s"] or not clutch["locked_at_end"]):
        figures.append(clutch_figure(series, out / "clutch.png", max(params["engine.full_load_torque_nm"])))
    if view is not None:
        from ..visual.rerun_view import StatusFrames

        ends = np.array([0.0, summary["duration_s"]])
        view.log_status(StatusFrames(ends, np.full(2, float(scenario.initial_gear)), np.full(2, np.nan), np.zeros(2),
                                     np.full(2, summary["real_time_factor"])))
    output_s = summary["wall_time_s"] - summary["simulation_wall_time_s"]
    print(f"peak damper torque {summary['peak_damper_torque_nm']:.2f} N*m at {summary['peak_time_s']:.4f} s; "
          f"real-time factor {summary['real_time_factor']:.1f} ({summary['simulation_wall_time_s']:.3f} s simulating; "
          f"{output_s:.3f} s more for the table and the figures' series, most of it once per process: pyarrow "
          f"loads pandas on the first write)")
    if clutch is not None and figures[-1].name == "clutch.png":
        locks = ", ".join(f"{t:.3f}" for t in clutch["locks_s"]) or "none"
        print(f"clutch: {clutch['energy_kj']:.3f} kJ of heat; locks at {locks} s, {len(clutch['unlocks_s'])} unlocks; "
              f"engine speed at least {summary['engine_speed_rpm_lowest']:.0f} rpm"
              + (f"; the engine stalled at {summary['engine']['stalls_s'][0]:.3f} s" if summary.get("engine", {}).get("stalls_s") else ""))
    print(f"wrote {out / 'summary.json'}, run.parquet ({summary['rows_written']} rows) and "
          f"{', '.join(f.name for f in figures)} in {out}")
    if args.record:
        from ..recording.offline import record_scenario

        bag = out / "bag"
        if bag.exists():
            raise ParameterError(f"--record: {bag} already exists; a bag is never overwritten (choose another --out)")
        # the bag's parameters name the scenario, so that `replay --resimulate` starts where this run did
        if scenario.profile is not None:
            named = {"scenario": "profile", "profile.path": str(Path(scenario.profile.path).resolve())}
        elif scenario.name == "tip_in_tip_out":
            named = {"scenario": "tip_in_tip_out", "tip_out.duration_s": scenario.duration_s}
        elif scenario.name in ("engine_start", "idle", "launch", "stall"):
            named = {"scenario": scenario.name, f"{scenario.name}.duration_s": scenario.duration_s}
        elif scenario.name == "idle_in_gear":
            named = {"scenario": scenario.name, "idle.duration_s": scenario.duration_s}
        else:
            named = {"scenario": "paper_step", "paper_step.duration_s": scenario.duration_s}
        try:
            recorder = record_scenario(params.with_overrides(named), bag, scenario=scenario)
        except BagError as exc:  # no room to start the bag
            raise OutputError(f"--record: {exc}") from None
        kept = recorder.writer.message_count
        if recorder.error is not None:
            raise OutputError(f"--record: {recorder.error}; the bag {bag} holds {kept} messages, "
                              f"{_bag_seconds(bag):.3f} s of the run's {scenario.duration_s:g} s")
        print(f"recorded {kept} messages to the bag {bag}")
    close_view(view)
    return 0


def _bag_seconds(bag: Path) -> float:
    from ..recording.bag import read_metadata

    try:
        return read_metadata(bag)["duration"]["nanoseconds"] * 1e-9
    except (BagError, KeyError, TypeError):
        return 0.0


def cmd_replay(args: argparse.Namespace) -> int:
    from ..recording import replay
    from ..recording.bag import bag_info

    if not (args.info or args.resimulate or args.publish or args.rerun != "off"):
        raise ParameterError("replay: say what to do: --publish, --resimulate, --info and/or --rerun MODE")
    status = 0
    if args.info:
        print(bag_info(args.bag))
    if args.rerun != "off":
        from ..visual.rerun_view import frames_from_bag

        frames, st, events, elements = frames_from_bag(args.bag)
        rrd = (args.out / "run.rrd") if args.out else args.bag.with_name(args.bag.name + ".rrd")
        view = open_view(args, rrd, elements, name=f"replay {args.bag.name}")
        view.log(frames)
        view.log_status(st)
        for t, text in events:
            view.event(t, text)
        close_view(view)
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
    from ..recording.bag import bag_info, repair_bag

    if args.action == "info":
        print(bag_info(args.bag))
    else:
        for line in repair_bag(args.bag):
            print(line)
        print(f"wrote {args.bag / 'metadata.yaml'}")
    return 0


def register(sub) -> None:
    """This family's commands on the ``clutch-damper`` parser."""
    sim = sub.add_parser("simulate", help="run a scenario offline; summary.json and figures")
    add_model_options(sim, "out/simulate")
    sim.add_argument("--scenario", default="paper_step",
                     help="paper_step (doc/model.md s5, experiment 1) | tip_in_tip_out (s6) | engine_start | idle "
                          "(s7: in neutral, the engine's own torque) | idle_in_gear | launch | stall (s8: the clutch "
                          "let in from standstill in launch.gear) | profile (with --profile)")
    from ..inputs.profiles import shipped_profile_names

    sim.add_argument("--profile", default=None, metavar="PATH",
                     help="an input profile (CSV or YAML; doc/profiles.md), or a shipped one by name: "
                          + ", ".join(shipped_profile_names()))
    sim.add_argument("--model", choices=("discrete", "conventional"), default=None)
    sim.add_argument("--duration", type=positive, default=None,
                     help="simulated seconds (default: the scenario's, e.g. paper_step.duration_s)")
    sim.add_argument("--record-interval", type=positive, default=None,
                     help="output interval in s (default: the node's publish interval, 1 / publish_rate_hz)")
    add_rerun_option(sim)
    sim.add_argument("--record", action="store_true",
                     help="also write the run, tick by tick as the node publishes it, to the bag OUT/bag/")
    sim.set_defaults(func=cmd_simulate)

    rp = sub.add_parser("replay", help="a recorded bag: into ROS (--publish), through the model (--resimulate), --info")
    rp.add_argument("bag", type=Path)
    rp.add_argument("--publish", action="store_true", help="play the topics into ROS with their original timing")
    rp.add_argument("--resimulate", action="store_true", help="re-run the model on the recorded inputs and compare")
    rp.add_argument("--info", action="store_true", help="what `ros2 bag info` prints")
    add_rerun_option(rp)
    rp.add_argument("--out", type=Path, default=None,
                    help="--rerun save: write OUT/run.rrd (default: BAG.rrd beside the bag)")
    rp.add_argument("--rate", type=positive, default=1.0, help="--publish: time scale (2 = twice as fast)")
    rp.add_argument("--loop", action="store_true", help="--publish: play again and again until interrupted")
    rp.add_argument("--topics", nargs="+", default=None, help="--publish: only these topics")
    rp.add_argument("--clock", type=nonnegative, nargs="?", const=100.0, default=0.0, metavar="HZ",
                    help="--publish: publish /clock from the bag time at HZ (default 100)")
    rp.add_argument("--delay", type=nonnegative, default=1.0, help="--publish: seconds to wait for discovery first")
    rp.add_argument("--wait-for-subscribers", type=nonnegative, default=0.0, metavar="S",
                    help="--publish: then wait up to S seconds until every played topic has a subscriber")
    rp.set_defaults(func=cmd_replay)

    bag = sub.add_parser("bag", help="bag tools: info, repair (a bag cut short by a crash or a full disk)")
    bag.add_argument("action", choices=("info", "repair"))
    bag.add_argument("bag", type=Path)
    bag.set_defaults(func=cmd_bag)
