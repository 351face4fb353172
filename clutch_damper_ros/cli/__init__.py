"""The ``clutch-damper`` command: one module per family of commands, a table of them here.

Each family module parses its commands' options, calls the library and prints; what a command
computes lives in the packages below (model, analyses, benchmarks, studies, ...).  Every error
the project raises for bad input ends here as exit code 2 with one line on stderr; output that
could not be written (a full disk under ``simulate``) as exit code 3.
"""

from __future__ import annotations

import argparse
import sys

from .. import __version__
from ..model.parameters import ParameterError
from ..model.simulation import DivergenceError
from ..recording.bag import BagError
from .common import EXIT_BAD_INPUT, EXIT_OUTPUT_LOST, OutputError
from .numbers import show_defaults
from . import benchmarks, closed_loop, fmu, loops, runs, studies, vibration

# the families, in the order `clutch-damper --help` lists their commands
FAMILIES = (runs, loops, vibration, studies, closed_loop, fmu, benchmarks)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="clutch-damper", description=(
        "A clutch damper modelled coil by coil in a 6-DOF powertrain: runs, bench loops, vibration, "
        "identification, studies, closed loop, FMU and benchmarks."))
    parser.add_argument("--version", action="version", version=f"clutch_damper_ros {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for family in FAMILIES:
        family.register(sub)
    for command in sub.choices.values():
        show_defaults(command)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except OutputError as exc:
        print(f"clutch-damper: error: {exc}", file=sys.stderr)
        return EXIT_OUTPUT_LOST
    except (ParameterError, ValueError, DivergenceError, BagError) as exc:
        print(f"clutch-damper: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT

