"""Figures of merit from results: peak torque, hysteresis loops (paper s4.3, Figs. 9-10)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..model.simulation import Result


@dataclass(frozen=True)
class LoopFigures:
    """One hysteresis loop: damper torque (pump side) against wind-up angle over one cycle."""

    loop_area_j: float  # dissipated energy per cycle, closed integral of T d(theta)
    shape_ratio: float  # thickness at 80 % of the stroke amplitude over thickness at the centre
    equivalent_stiffness_nm_per_rad: float  # first-harmonic in-phase part
    equivalent_damping_nms_per_rad: float  # first-harmonic quadrature part, = area / (pi w A^2)
    amplitude_rad: float
    centre_rad: float

    def as_dict(self) -> dict:
        return asdict(self)


def last_cycle(result: Result, frequency_hz: float) -> slice:
    """Rows of the last full cycle (inclusive of both ends)."""
    t = result.time_s
    period = 1.0 / frequency_hz
    start = np.searchsorted(t, t[-1] - period - 1e-12)
    return slice(int(start), t.size)


def cycle_rows(result: Result, frequency_hz: float, index: int) -> slice:
    """Rows of cycle ``index`` (0: the first) of a run from t = 0 (inclusive of both ends)."""
    start, end = np.searchsorted(result.time_s, np.array([index, index + 1]) / frequency_hz - 1e-12)
    return slice(int(start), int(end) + 1)


def _branch(theta: np.ndarray, torque: np.ndarray, at: float) -> float:
    order = np.argsort(theta)
    return float(np.interp(at, theta[order], torque[order]))


def loop_figures(windup_rad: np.ndarray, torque_nm: np.ndarray, time_s: np.ndarray, frequency_hz: float) -> LoopFigures:
    """Figures of one closed cycle sampled as (time, wind-up, torque).

    Loading branch: wind-up increasing; unloading: decreasing.  The thickness at angle a is
    T_load(a) - T_unload(a); ``shape_ratio`` averages it at centre +- 0.8 amplitude and divides
    by the thickness at the centre: an ellipse gives sqrt(1 - 0.8^2) = 0.6, a parallelogram 1, a
    loop pinched at its centre more than 1; NaN where the centre has no thickness or the loop
    crosses itself.
    """
    theta = np.asarray(windup_rad, dtype=float)
    torque = np.asarray(torque_nm, dtype=float)
    t = np.asarray(time_s, dtype=float)
    area = float(np.sum(0.5 * (torque[1:] + torque[:-1]) * np.diff(theta)))
    lo, hi = float(theta.min()), float(theta.max())
    centre = 0.5 * (lo + hi)
    amplitude = 0.5 * (hi - lo)
    rate = np.gradient(theta, t)
    loading = rate > 0.0
    unloading = rate < 0.0

    def thickness(at: float) -> float:
        return _branch(theta[loading], torque[loading], at) - _branch(theta[unloading], torque[unloading], at)

    middle = thickness(centre)
    edges = 0.5 * (thickness(centre - 0.8 * amplitude) + thickness(centre + 0.8 * amplitude))
    # no ratio where the loop has no thickness at its centre or crosses itself (a figure eight):
    # a quotient of thicknesses of either sign is not a shape
    shape = edges / middle if middle > 1e-12 and edges >= 0.0 else math.nan
    # first harmonic about the centre: theta - centre = -A cos(w t) for the bench motion
    w = 2.0 * math.pi * frequency_hz
    phase = w * (t - t[0])
    span = t[-1] - t[0]
    cos_c = 2.0 / span * np.trapezoid(torque * np.cos(phase), t)
    sin_c = 2.0 / span * np.trapezoid(torque * np.sin(phase), t)
    # T ~ k (theta - centre) + c theta' = -k A cos + c A w sin
    stiffness = -cos_c / amplitude if amplitude > 0 else math.nan
    damping = sin_c / (amplitude * w) if amplitude > 0 else math.nan
    return LoopFigures(area, shape, float(stiffness), float(damping), amplitude, centre)


def peak(result: Result) -> tuple[float, float]:
    """(peak damper torque on the pump side in N*m, its time in s) over the recorded rows."""
    i = int(np.argmax(result.damper_torque_pump_side_nm))
    return float(result.damper_torque_pump_side_nm[i]), float(result.time_s[i])


def segment_compressions(displacement_m: np.ndarray, windup_rad: float, radius_m: float, consistent: bool) -> np.ndarray:
    """d_j = x_j - x_{j+1}, j = 0..J, along one spring at one instant (doc/model.md s1; s6.1 for the
    ends): x_0 = R w and x_{J+1} = 0 in the paper formulation; x_0 = R max(w, 0) and
    x_{J+1} = R min(w, 0) in the consistent one.  Positive = compressed, in drive and coast."""
    x_wind = radius_m * windup_rad
    first, last = (max(x_wind, 0.0), min(x_wind, 0.0)) if consistent else (x_wind, 0.0)
    chain = np.concatenate(([first], np.asarray(displacement_m, dtype=float), [last]))
    return chain[:-1] - chain[1:]


def compression_evenness(displacement_m: np.ndarray, windup_rad: float, radius_m: float,
                         consistent: bool) -> tuple[float, float]:
    """(near, far): the compression of the segment at the loaded flange (the pump's in drive, the
    turbine's in coast) and of the one at the other end, each over the mean compression (1 and 1
    for a spring compressed linearly; the paper's "end coil partly inactive" is far < 1; NaN for
    a spring not compressed at all)."""
    d = segment_compressions(displacement_m, windup_rad, radius_m, consistent)
    mean = float(np.mean(d))
    if mean == 0.0:
        return math.nan, math.nan
    near, far = (d[0], d[-1]) if windup_rad >= 0.0 else (d[-1], d[0])
    return float(near / mean), float(far / mean)
