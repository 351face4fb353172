"""What every command shares: the model options, the parameter set they make, progress, JSON,
the output folder, the Rerun view."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Callable

from ..model.parameters import DEFAULT_CONFIG, ParameterError, Parameters, load_parameters
from .numbers import port, positive, positive_int


class OutputError(RuntimeError):
    """A run whose output could not be written (a full disk): exit code 3, not 2 (bad input)."""


EXIT_BAD_INPUT, EXIT_OUTPUT_LOST = 2, 3


# --- shared plumbing ------------------------------------------------------------------------------
def add_model_options(p: argparse.ArgumentParser, out_default: str | None) -> None:
    p.add_argument("--config", type=Path, default=None, help=f"parameter file (default {DEFAULT_CONFIG})")
    p.add_argument("--overlay", action="append", default=[], type=Path, metavar="FILE",
                   help="a partial parameter file laid over --config (repeatable), e.g. identify's fitted.yaml")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one parameter, e.g. --set friction.static_coefficient=0.08")
    p.add_argument("--elements", type=positive_int, default=None, help="J, coil elements per spring")
    p.add_argument("--dt", type=positive, default=None, help="integrator step in s")
    if out_default is not None:
        p.add_argument("--out", type=Path, default=Path(out_default), help="output folder")


def parameters_from(args: argparse.Namespace, model: str | None = None) -> Parameters:
    from ..model.parameters import apply_overlay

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


def progress_printer(label: str) -> Callable[[float, float], None]:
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


def write_json(path: Path, data: object) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n", encoding="utf-8")


def out_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"--out {path}: cannot create the output folder: {exc.strerror}") from None
    return path


def add_rerun_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rerun", default="off", metavar="MODE",
                   help="off | save (OUT/run.rrd) | serve (gRPC on loopback) | spawn | save+serve | save+spawn")
    p.add_argument("--rerun-port", type=port, default=9876, help="gRPC port for serve / spawn")


def open_view(args: argparse.Namespace, rrd: Path, elements, roots=None, name: str = "clutch damper"):
    from ..visual.rerun_view import RerunError, RerunView, parse_mode

    try:
        mode = parse_mode(args.rerun)
        if mode == "off":
            return None
        return RerunView(mode, elements, rrd, args.rerun_port, recording_name=name, roots=roots)
    except RerunError as exc:
        raise ParameterError(f"--rerun {args.rerun}: {exc}") from None


def close_view(view) -> None:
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


SCENARIOS = ("paper_step", "tip_in_tip_out", "engine_start", "idle", "idle_in_gear", "launch", "stall", "profile")


def scenario_from_args(args: argparse.Namespace, params: Parameters):
    """--scenario NAME / --profile PATH (which implies --scenario profile)."""
    from ..inputs.profiles import ProfileError
    from ..inputs.scenarios import named

    name = "profile" if getattr(args, "profile", None) else args.scenario
    if name not in SCENARIOS:
        raise ParameterError(f"--scenario {name!r}: known scenarios are {', '.join(SCENARIOS)}")
    if name == "profile" and not args.profile:
        from ..inputs.profiles import shipped_profile_names

        raise ParameterError("--scenario profile needs --profile PATH (a CSV or YAML profile, or a shipped one: "
                             f"{', '.join(shipped_profile_names())})")
    try:
        return named(params, name, args.duration, profile=args.profile)
    except ProfileError as exc:
        raise ParameterError(f"--profile: {exc}") from None
