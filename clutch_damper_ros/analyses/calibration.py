"""Calibration: one parameter fitted so that the paper run peaks at the target, and the value
written into a parameter file in place (what `clutch-damper calibrate` does)."""

from __future__ import annotations

import re
from pathlib import Path

from ..model.parameters import ParameterError, Parameters
from ..runs.runner import run_scenario
from ..inputs.scenarios import paper_step


CALIBRATION_KEY = "driveline.drive_shafts.damping_nms_per_rad"
CALIBRATION_TARGET_NM = 145.0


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
