"""The damper's quasi-static characteristic on the bench (no ROS import; doc/dmf.md): a slow
stroke at low speed, each stage's rate and where the stages and the end stop begin.

The configured rates are closed forms: the arc springs' n_s R^2 k (doc/model.md s1, the rate of
J + 1 segments of (J + 1) k in series at radius R, n_s springs in parallel), then each nested
spring's n_s R^2 k_c added beyond its free angle (arc_spring.<name>, model/nested_springs.py; or a
lumped stage, inner_damper.*), and the end stop beyond its angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..inputs.scenarios import bench_hysteresis
from ..model.parameters import Parameters
from ..runs import run_scenario
from ..units import rpm_to_rad_per_s

SLOW_RPM = 100.0  # the bench's speed: the coils' centrifugal load 1/400 of its value at 2000 rpm
SLOW_HZ = 0.2  # the stroke's frequency: the coils' inertia forces negligible


def stage_starts(params: Parameters) -> list[tuple[float, float]]:
    """(free angle in rad, rate it adds in N*m/rad) of each stage in order: the outer spring's
    n_s R^2 k (doc/model.md s1) from 0, each nested spring's n_s R^2 k_c from its free angle, a
    lumped stage (inner_damper.*) from its engage angle."""
    scale = params["arc_spring.count"] * params["arc_spring.radius_m"] ** 2
    stages = [(0.0, scale * params["arc_spring.rate_n_per_m"])]
    stages += [(spring.free_angle_rad, scale * spring.rate_n_per_m) for spring in params.nested_springs]
    if params["inner_damper.enabled"]:
        stages.append((params["inner_damper.engage_angle_rad"], params["inner_damper.stiffness_nm_per_rad"]))
    return sorted(stages)


def stage_rates(params: Parameters) -> list[float]:
    """The configured rates, N*m/rad: each stage's, the sum of the springs carrying there."""
    return [float(r) for r in np.cumsum([rate for _, rate in stage_starts(params)])]


@dataclass(frozen=True)
class Characteristic:
    """What a slow stroke shows (``characteristic``); angles in rad, rates in N*m/rad."""

    rates: list[float]  # each stage's measured slope
    configured: list[float]  # stage_rates
    knee_rad: float  # where the first two stages' lines meet (NaN with one stage)
    free_angle_rad: float  # configured (NaN with one stage)
    knees_rad: list[float]  # where each stage's line meets the next one's
    free_angles_rad: list[float]  # configured: where each stage after the first begins
    solid_rad: float  # where the last stage's line meets the end stop's (NaN without one)
    stop_angle_rad: float  # configured (NaN without one)
    stroke_rad: float  # the stroke's top
    hysteresis_nm: float  # loading minus unloading torque at half the first stage's span
    windup_rad: np.ndarray  # the stroke as recorded, every 1 ms
    torque_nm: np.ndarray  # the damper torque, pump side


def characteristic(params: Parameters) -> Characteristic:
    """A slow stroke from 0 to beyond the end stop (or to 0.5 rad past the last knee) at SLOW_RPM
    and SLOW_HZ, on the bench.  The coils' normal force keeps its redirection part, which grows
    with the spring force; the centrifugal part is all but gone.  Each stage's slope is the mean
    of the loading and the unloading branch's (the friction's share cancels), fitted over the
    middle 70 % of the stage; the knees are where the fitted lines meet.  The friction control
    plate is off: it is friction, not a rate, and after each reversal it leaves one branch alone
    over its clearance, so the branches' mean would not cancel it (its own loop: doc/dmf.md)."""
    params = params.with_overrides({"control_plate.enabled": False})
    frees = [angle for angle, _ in stage_starts(params)[1:]]
    two = bool(frees)
    free = frees[0] if two else math.nan
    stop = params["end_stop.angle_rad"] if params["end_stop.enabled"] else math.nan
    top = stop + 0.03 if params["end_stop.enabled"] else (frees[-1] if two else 0.0) + 0.5
    result = run_scenario(params, bench_hysteresis(params, engine_speed_rad_per_s=rpm_to_rad_per_s(SLOW_RPM),
                                                   amplitude_rad=top / 2, mean_windup_rad=top / 2,
                                                   frequency_hz=SLOW_HZ, cycles=1))
    w, torque = result.windup_rad, result.damper_torque_pump_side_nm
    rising = np.gradient(w) > 0

    def line(lo: float, hi: float) -> np.ndarray:  # (slope, intercept), the mean of the two branches'
        span = hi - lo
        inside = (w > lo + 0.15 * span) & (w < hi - 0.15 * span)
        return 0.5 * (np.polyfit(w[inside & rising], torque[inside & rising], 1)
                      + np.polyfit(w[inside & ~rising], torque[inside & ~rising], 1))

    def meet(a: np.ndarray, b: np.ndarray) -> float:
        return float((b[1] - a[1]) / (a[0] - b[0]))

    edges = [0.0] + frees + ([stop] if params["end_stop.enabled"] else [top])
    lines = [line(lo, hi) for lo, hi in zip(edges[:-1], edges[1:])]
    solid = meet(lines[-1], line(stop, top)) if params["end_stop.enabled"] else math.nan
    mid = 0.5 * edges[1]
    near = np.abs(w - mid) < 0.1 * edges[1]
    hysteresis = (np.interp(mid, *sorted_branch(w[near & rising], torque[near & rising]))
                  - np.interp(mid, *sorted_branch(w[near & ~rising], torque[near & ~rising])))
    return Characteristic(rates=[float(a[0]) for a in lines], configured=stage_rates(params),
                          knee_rad=meet(lines[0], lines[1]) if two else math.nan, free_angle_rad=free,
                          knees_rad=[meet(a, b) for a, b in zip(lines[:-1], lines[1:])], free_angles_rad=frees,
                          solid_rad=solid, stop_angle_rad=stop, stroke_rad=top, hysteresis_nm=float(hysteresis),
                          windup_rad=w, torque_nm=torque)


def sorted_branch(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A branch of a loop as a function of the angle, for np.interp."""
    order = np.argsort(x)
    return x[order], y[order]
