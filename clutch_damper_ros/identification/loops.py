"""Measured hysteresis loops from a test bench: reading, checking, and the bench motion they imply.

A loop file is a CSV with the units in the header::

    # any comment lines
    time [s],engine speed [rpm],windup [deg],damper torque [N*m]
    0.000,2000.0,0.0000,0.12
    ...

Columns (names without case or spaces/underscores mattering) and the units each accepts:

- ``time``: s, ms;
- ``engine speed``: rpm, rad/s;
- ``windup`` (theta_p - theta_t): rad, deg;
- ``damper torque`` (the pump side's, doc/model.md Eq. 8): N*m, N·m, Nm, kN*m.

One file holds one test at one held speed (several cycles).  The bench of the model
(doc/model.md s5, experiment 2) is driven by the measured wind-up itself, represented as a Fourier
series of the loop's cycle frequency (up to 16 harmonics), fitted to the record; the fit's
error is reported and a loop whose wind-up the series cannot follow within 1 % of its stroke
is refused.  No ROS import.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from ..units import rad_per_s_to_rpm, rpm_to_rad_per_s

UNITS = {
    "time": {"s": 1.0, "ms": 1e-3},
    "engine_speed": {"rpm": rpm_to_rad_per_s(1.0), "rad/s": 1.0},
    "windup": {"rad": 1.0, "deg": math.pi / 180.0},
    "damper_torque": {"n*m": 1.0, "n·m": 1.0, "nm": 1.0, "n.m": 1.0, "kn*m": 1e3},
}
HARMONICS = 16
WINDUP_FIT_TOLERANCE = 0.01  # of the stroke


class LoopError(ValueError):
    """A loop file that cannot be used; the message names the file, the line and the column."""


@dataclass(frozen=True)
class MeasuredLoop:
    path: str
    time_s: np.ndarray
    engine_speed_rad_per_s: float  # the held speed (the record's mean)
    windup_rad: np.ndarray
    torque_nm: np.ndarray
    frequency_hz: float  # the cycle frequency
    harmonics: np.ndarray  # (K, 2): cos and sin coefficients of k f, k = 1..K, rad
    mean_windup_rad: float
    windup_fit_error_rad: float  # RMS of the series against the measured wind-up

    @property
    def engine_speed_rpm(self) -> float:
        return rad_per_s_to_rpm(self.engine_speed_rad_per_s)

    @property
    def cycles(self) -> float:
        return (self.time_s[-1] - self.time_s[0]) * self.frequency_hz

    def last_cycle(self) -> slice:
        start = int(np.searchsorted(self.time_s, self.time_s[-1] - 1.0 / self.frequency_hz - 1e-12))
        return slice(start, self.time_s.size)


def _column_key(name: str) -> str:
    return re.sub(r"[\s_\-]+", "_", name.strip().lower())


def _header(cells: list[str], where: str) -> dict[str, tuple[int, float]]:
    """column key -> (index, factor to SI)."""
    found: dict[str, tuple[int, float]] = {}
    for index, cell in enumerate(cells):
        match = re.match(r"^\s*([^\[\]]+?)\s*\[\s*([^\[\]]*?)\s*\]\s*$", cell)
        if not match:
            raise LoopError(f"{where}, column {index + 1} ('{cell.strip()}'): no unit; write it as 'name [unit]'")
        key, unit = _column_key(match.group(1)), match.group(2).lower().replace(" ", "")
        if key not in UNITS:
            continue  # other columns are allowed and ignored
        if unit not in UNITS[key]:
            raise LoopError(f"{where}, column '{cell.strip()}': unknown unit '{match.group(2)}' "
                            f"(known: {', '.join(UNITS[key])})")
        found[key] = (index, UNITS[key][unit])
    for key in UNITS:
        if key not in found:
            raise LoopError(f"{where}: missing column '{key.replace('_', ' ')} [unit]' "
                            f"(units: {', '.join(UNITS[key])})")
    return found


def cycle_frequency(t: np.ndarray, windup: np.ndarray) -> float:
    """The strongest frequency of the wind-up, refined by a parabola on the spectrum's peak."""
    n = t.size
    dt = (t[-1] - t[0]) / (n - 1)
    padded = 16 * n
    spectrum = np.abs(np.fft.rfft((windup - windup.mean()) * np.hanning(n), padded))
    k = int(np.argmax(spectrum[1:])) + 1
    if 1 <= k < spectrum.size - 1:
        a, b, c = np.log(spectrum[k - 1:k + 2] + 1e-300)
        k = k + 0.5 * (a - c) / (a - 2 * b + c)
    return float(k / (padded * dt))


def refine_frequency(t: np.ndarray, windup: np.ndarray, estimate_hz: float) -> float:
    """The fundamental that the Fourier series fits best, near the spectrum's estimate: a
    0.1 % error in it would misplace the last cycle by a few percent of the stroke."""
    from scipy.optimize import minimize_scalar

    span = 0.02 * estimate_hz
    best = minimize_scalar(lambda f: fourier_fit(t, windup, f)[2], bounds=(estimate_hz - span, estimate_hz + span),
                           method="bounded", options={"xatol": 1e-9 * estimate_hz})
    return float(best.x)


def fourier_fit(t: np.ndarray, windup: np.ndarray, frequency_hz: float, harmonics: int = HARMONICS):
    """(mean, (K, 2) cos/sin coefficients, RMS error) of the least-squares series."""
    w = 2.0 * math.pi * frequency_hz
    columns = [np.ones_like(t)]
    for k in range(1, harmonics + 1):
        columns += [np.cos(k * w * t), np.sin(k * w * t)]
    basis = np.column_stack(columns)
    coef, *_ = np.linalg.lstsq(basis, windup, rcond=None)
    error = float(np.sqrt(np.mean((basis @ coef - windup) ** 2)))
    return float(coef[0]), coef[1:].reshape(harmonics, 2), error


def read_loop(path: str | Path) -> MeasuredLoop:
    path = Path(path)
    source = str(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise LoopError(f"{source}: cannot read the loop file: {exc}") from None
    rows = [(n, line) for n, line in enumerate(lines, start=1) if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise LoopError(f"{source}: empty (expected a header 'time [s],engine speed [rpm],windup [deg],damper torque [N*m]')")
    header_line, header = rows[0]
    columns = _header(next(csv.reader([header])), f"{source}, line {header_line} (header)")
    names = {index: next(csv.reader([header]))[index].strip() for index, _ in columns.values()}
    data = {key: [] for key in UNITS}
    for number, line in rows[1:]:
        cells = next(csv.reader([line]))
        for key, (index, factor) in columns.items():
            where = f"{source}, line {number}, column '{names[index]}'"
            if index >= len(cells):
                raise LoopError(f"{where}: missing value")
            try:
                value = float(cells[index])
            except ValueError:
                raise LoopError(f"{where}: {cells[index].strip()!r} is not a number") from None
            if not math.isfinite(value):
                raise LoopError(f"{where}: {cells[index].strip()!r} is not a finite number")
            data[key].append(value * factor)
        if len(data["time"]) > 1 and data["time"][-1] <= data["time"][-2]:
            raise LoopError(f"{source}, line {number}, column '{names[columns['time'][0]]}': the time does not increase")
    if len(data["time"]) < 8:
        raise LoopError(f"{source}: {len(data['time'])} rows; a loop needs at least one cycle of samples")
    t = np.array(data["time"]) - data["time"][0]
    windup = np.array(data["windup"])
    frequency = refine_frequency(t, windup, cycle_frequency(t, windup))
    cycles = t[-1] * frequency
    if cycles < 1.0 - 1e-6:
        raise LoopError(f"{source}: the record holds {cycles:.2f} cycles of {frequency:.3g} Hz; a loop needs at least one")
    mean, harmonics, error = fourier_fit(t, windup, frequency)
    stroke = float(windup.max() - windup.min())
    if error > WINDUP_FIT_TOLERANCE * stroke:
        raise LoopError(f"{source}: the wind-up is not periodic at {frequency:.3g} Hz within 1 % of its stroke "
                        f"(RMS {error:.3g} rad against {stroke:.3g} rad); the bench model needs a periodic stroke")
    speed = float(np.mean(data["engine_speed"]))
    return MeasuredLoop(path=source, time_s=t, engine_speed_rad_per_s=speed, windup_rad=windup,
                        torque_nm=np.array(data["damper_torque"]), frequency_hz=frequency, harmonics=harmonics,
                        mean_windup_rad=mean, windup_fit_error_rad=error)


def read_loops(path: str | Path) -> list[MeasuredLoop]:
    """One CSV file, or every *.csv in a folder (by name)."""
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob("*.csv"))
        if not files:
            raise LoopError(f"{path}: no *.csv loop files in the folder")
        return [read_loop(f) for f in files]
    return [read_loop(path)]


def loop_scenario(loop: MeasuredLoop):
    """The bench the loop was measured on (doc/model.md s5, experiment 2): its held speed, its
    wind-up as the Fourier series, its length."""
    from ..inputs.scenarios import Bench, Scenario

    bench = Bench(speed_rad_per_s=loop.engine_speed_rad_per_s, amplitude_rad=0.0, mean_windup_rad=loop.mean_windup_rad,
                  frequency_hz=loop.frequency_hz, cycles=max(1, int(round(loop.cycles))),
                  harmonics=tuple((float(a), float(b)) for a, b in loop.harmonics))
    return Scenario(name="bench_hysteresis", duration_s=float(loop.time_s[-1]), bench=bench)


def write_loop(path: Path, time_s: np.ndarray, engine_speed_rpm: float, windup_rad: np.ndarray, torque_nm: np.ndarray,
               comment: str = "") -> Path:
    """A loop file in this format (used for synthetic loops: tests, the docs' figures)."""
    with open(path, "w", encoding="utf-8") as f:
        if comment:
            f.write(f"# {comment}\n")
        f.write("time [s],engine speed [rpm],windup [rad],damper torque [N*m]\n")
        for t, w, q in zip(time_s, windup_rad, torque_nm):
            f.write(f"{t:.6f},{engine_speed_rpm:.3f},{w:.9f},{q:.6f}\n")
    return path


SYNTHETIC_TOLERANCE_SCALE = 0.01  # the truth's runs: 1/100 of the file's tolerances ...
SYNTHETIC_FRICTION_TOLERANCE = 1e-6  # ... and a friction pass wherever the line misses by this x mu_s |N|


def converged_stepping(params):
    """``params`` stepped as a converged reference (doc/integrator.md): the controlled step at
    SYNTHETIC_TOLERANCE_SCALE of the tolerances, passes decided at SYNTHETIC_FRICTION_TOLERANCE.
    A synthetic bench is the physics, not the solver: made at the default stepping, its loops
    carry the default's step error (1e-3 passes), and the fit (fixed 0.25 ms, 1e-6 passes) then
    put K_s at 1.63e6 against a true 1.5e5, outside its interval."""
    return params.with_overrides({
        "integrator.error_control": True,
        "integrator.relative_tolerance": params["integrator.relative_tolerance"] * SYNTHETIC_TOLERANCE_SCALE,
        "integrator.absolute_tolerance_nm": params["integrator.absolute_tolerance_nm"] * SYNTHETIC_TOLERANCE_SCALE,
        "integrator.friction_tolerance": SYNTHETIC_FRICTION_TOLERANCE}, origin="synthetic")


def synthetic_loops(params, speeds_rpm, folder: Path, noise: float = 0.01, seed: int = 0,
                    amplitude_rad: float = 0.1, mean_windup_rad: float = 0.2) -> list[Path]:
    """Loop files the model makes with ``params`` (a known truth) at converged stepping
    (converged_stepping): the bench at each speed, a stroke mean +- amplitude (clear of w = 0,
    where the consistent formulation's torque steps), Gaussian torque noise of ``noise`` times
    the torque's standard deviation, 1 ms samples."""
    from ..runs.runner import run_scenario
    from ..inputs.scenarios import bench_hysteresis

    params = converged_stepping(params)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    paths = []
    for rpm in speeds_rpm:
        run = run_scenario(params, bench_hysteresis(params, rpm_to_rad_per_s(rpm), amplitude_rad=amplitude_rad,
                                                    mean_windup_rad=mean_windup_rad), record_interval_s=1e-3)
        torque = run.damper_torque_pump_side_nm
        noisy = torque + noise * float(np.std(torque)) * rng.standard_normal(torque.size)
        paths.append(write_loop(folder / f"loop_{rpm:.0f}rpm.csv", run.time_s, rpm, run.windup_rad, noisy,
                                comment=f"synthetic: the model with a known truth, {noise:.0%} torque noise"))
    return paths
