"""The command line's numbers: each numeric option is checked where argparse parses it, so a bad
value gets argparse's one-line message and exit 2, never a traceback from deep in a run.

Each checker is an argparse ``type``; its ``bad`` is a value it refuses (test_cli walks every
command's options with it), and show_defaults here shows each option's default.
"""

from __future__ import annotations

import argparse
import math


class Number:
    """A finite float (``integer``: an int) within [``low``, ``high``] (``low_open``: > low)."""

    def __init__(self, name: str, low: float = -math.inf, high: float = math.inf, low_open: bool = False,
                 integer: bool = False, bad: str = "nan"):
        self.__name__ = name  # argparse names the type in "invalid <name> value"
        self.low, self.high, self.low_open, self.integer, self.bad = low, high, low_open, integer, bad

    def __call__(self, text: str):
        try:
            value = int(text) if self.integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if self.integer else 'a number'}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r}: must be a finite number")
        too_low = value <= self.low if self.low_open else value < self.low
        if too_low or value > self.high:
            raise argparse.ArgumentTypeError(f"{text}: must be {self.requirement}")
        return value

    @property
    def requirement(self) -> str:
        if self.high < math.inf:
            return f"{self.low:g} ... {self.high:g}"
        if self.low == -math.inf:
            return "finite"
        return f"{'>' if self.low_open else '>='} {self.low:g}"

    def __repr__(self) -> str:
        return self.__name__


finite = Number("number")                                              # e.g. a mean torque, a mean wind-up
positive = Number("positive number", 0.0, low_open=True, bad="-1")       # durations, rates, amplitudes
nonnegative = Number("non-negative number", 0.0, bad="-1")             # speeds that may be zero, delays
positive_int = Number("positive integer", 1, integer=True, bad="0")      # counts, periods, elements
nonnegative_int = Number("non-negative integer", 0, integer=True, bad="-1")  # a gear (0: neutral)
port = Number("port", 1, 65535, integer=True, bad="70000")

CHECKERS = (finite, positive, nonnegative, positive_int, nonnegative_int, port)


def show_defaults(parser: argparse.ArgumentParser) -> None:
    """Append each option's default to its help, unless the help names it already."""
    for action in parser._actions:
        text = action.help or ""
        default = action.default
        if (not action.option_strings or "default" in text or default in (None, False, argparse.SUPPRESS)
                or isinstance(action, argparse._HelpAction) or text == argparse.SUPPRESS):
            continue
        if isinstance(default, (list, tuple)):
            if not default:
                continue
            shown = " ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in default)
        else:
            shown = f"{default:g}" if isinstance(default, float) else str(default)
        action.help = f"{text} (default {shown.replace('%', '%%')})".lstrip()
