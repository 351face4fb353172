"""What the error control buys: accuracy against tolerance and against cost (issue 19's tables).

Two benchmarks, both printed by ``clutch-damper bench`` (and the docs' tables made by
``doc/scripts/measure_error_control.py`` from the same functions):

``work_precision``  error against cost on the 6000 rpm bench loop (its loop area) and on the
                    paper run (its largest torque difference over its peak: the peak alone is
                    met by every step), for fixed steps of several sizes and the controlled
                    step at several tolerances, all in one run; references: the same run in
                    fixed steps of 1 ms / 128.
``accuracy_grid``   bench loops over engine speed x friction level x Stribeck drop x
                    formulation at the default tolerance against the same loop at 1/100 of
                    it (the converged reference), and at 1/10 of it (convergence): loop area,
                    peak torque and the largest difference sample by sample.  With a Stribeck
                    drop one cycle's area scatters by 0.5-1 % from cycle to cycle at any
                    stepping (the stick-slip is irregular: doc/integrator.md), so there the
                    figures are means over cycles 2 to ``STRIBECK_CYCLES``, with their scatter;
                    and 1/100 of the tolerance has not converged there (it moves by up to 1 %
                    from 1/100 to 1/1000), so the reference is 1/1000 of it, and how far 1/100
                    lies from it is reported.
``radau_check``     a bench loop against ``solve_ivp`` Radau at two tolerances: whether the
                    kernel's reference is the ODE's, and whether the ODE itself is sensitive
                    where the kernel's tolerances disagree (a Stribeck drop).

Costs are the kernel's wall time, best of ``repeats`` (the machines are shared), and the
substeps taken.  Nothing here is asserted: the functions return rows, the caller prints them
(the tests check a few grid points themselves).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from ..analyses.measures import cycle_rows, last_cycle, loop_figures
from ..model.parameters import Parameters
from ..model.reference import solve_bench_reference
from ..runs.runner import run_scenario
from ..inputs.scenarios import bench_hysteresis, paper_step
from ..units import rpm_to_rad_per_s
from ..model.simulation import Result

FIXED_STEPS_S = (1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5)
RELATIVE_TOLERANCES = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4)
OTHER_ESTIMATE_TOLERANCES = (3e-3, 1e-3)  # the estimate the parameter file does not choose, for comparison
REFERENCE_STEP_S = 1e-3 / 128
TARGET = 0.005  # the 0.5 %: loop area and peak torque
STRIBECK_CYCLES = 12  # a Stribeck drop's grid loops: cycles 2..12 averaged (11 samples of an irregular cycle)
REFERENCE_SCALE = 1e-2  # the grid's reference: this x the tolerance, ...
STRIBECK_REFERENCE_SCALE = 1e-3  # ... with a Stribeck drop this (1/100 is up to 1 % off it there; doc/integrator.md)


def fixed_steps(step_s: float) -> dict:
    return {"integrator.error_control": False, "integrator.time_step_s": step_s}


def tolerance(params: Parameters, scale: float) -> dict:
    """The controlled step at ``scale`` x the parameter file's tolerances."""
    return {"integrator.error_control": True,
            "integrator.relative_tolerance": params["integrator.relative_tolerance"] * scale,
            "integrator.absolute_tolerance_nm": params["integrator.absolute_tolerance_nm"] * scale}


def relative_tolerance(params: Parameters, rtol: float) -> dict:
    """The controlled step at relative tolerance ``rtol``, the absolute one scaled with it."""
    return tolerance(params, rtol / params["integrator.relative_tolerance"])


def timed_run(params: Parameters, scenario, repeats: int) -> tuple[Result, float]:
    """(the result, the best wall time of ``repeats`` runs in s)."""
    best, result = np.inf, None
    for _ in range(max(repeats, 1)):
        start = time.perf_counter()
        result = run_scenario(params, scenario, record_interval_s=1e-3)
        best = min(best, time.perf_counter() - start)
    return result, best


@dataclass(frozen=True)
class Loop:
    """A bench loop's figures: the last cycle's area and largest |torque| (or, over several
    cycles, their means over cycles 2 to the last), the last cycle's torque rows, and each
    averaged cycle's area."""

    area_j: float
    peak_nm: float
    torque_nm: np.ndarray
    result: Result
    wall_s: float
    cycle_areas_j: np.ndarray

    @property
    def area_scatter_rel(self) -> float:
        """The averaged cycles' areas: standard deviation over their mean (0 for one cycle)."""
        a = self.cycle_areas_j
        return float(a.std(ddof=1) / a.mean()) if a.size > 1 else 0.0

    @property
    def area_standard_error_rel(self) -> float:
        """The mean area's standard error over the mean."""
        return self.area_scatter_rel / math.sqrt(self.cycle_areas_j.size)


def bench_loop(params: Parameters, engine_speed_rpm: float, repeats: int = 1, cycles: int | None = None) -> Loop:
    """The ``hysteresis`` bench loop (bench.* of the parameter file) at this engine speed; with
    ``cycles``, that many cycles run and the figures are means over cycles 2 to the last."""
    if cycles is not None:
        params = params.with_overrides({"bench.cycles": cycles})
    scenario = bench_hysteresis(params, rpm_to_rad_per_s(engine_speed_rpm))
    result, wall = timed_run(params, scenario, repeats)
    frequency, t = scenario.bench.frequency_hz, result.time_s
    rows = last_cycle(result, frequency)
    torque = result.damper_torque_pump_side_nm[rows]
    if cycles is None:
        area = loop_figures(result.windup_rad[rows], torque, t[rows], frequency).loop_area_j
        return Loop(area, float(np.abs(torque).max()), torque, result, wall, np.array([area]))
    areas, peaks = [], []
    for c in range(1, cycles):
        one = cycle_rows(result, frequency, c)
        cycle_torque = result.damper_torque_pump_side_nm[one]
        areas.append(loop_figures(result.windup_rad[one], cycle_torque, t[one], frequency).loop_area_j)
        peaks.append(float(np.abs(cycle_torque).max()))
    return Loop(float(np.mean(areas)), float(np.mean(peaks)), torque, result, wall, np.array(areas))


@dataclass(frozen=True)
class WorkPrecisionRow:
    case: str  # "6000 rpm bench loop, mu = 0.07" | "paper run"
    stepping: str  # "fixed 0.25 ms" | "controlled rtol 0.001"
    controlled: bool  # with the parameter file's error estimate (the other's rows: ``estimate`` says)
    estimate: str  # "fixed step" | "divided_differences" | "step_doubling"
    error_rel: float  # loop area (bench) against the reference; paper run: the largest difference over the peak
    peak_error_rel: float  # the largest |torque| against the reference's
    largest_difference_nm: float  # sample by sample, 1 ms rows
    substeps: int
    wall_ms: float
    real_time_factor: float


def _wp_settings(params: Parameters, fixed, tolerances, other_tolerances):
    """(label, with the file's estimate, estimate, overrides) of each stepping of the table."""
    chosen = params["integrator.error_estimate"]
    other = "step_doubling" if chosen == "divided_differences" else "divided_differences"
    short = {"divided_differences": "differences", "step_doubling": "doubling"}
    return ([(f"fixed {h * 1e3:g} ms", False, "fixed step", fixed_steps(h)) for h in fixed]
            + [(f"controlled rtol {rtol:g}", True, chosen, relative_tolerance(params, rtol)) for rtol in tolerances]
            + [(f"{short[other]} rtol {rtol:g}", False, other,
                {**relative_tolerance(params, rtol), "integrator.error_estimate": other})
               for rtol in other_tolerances])


def work_precision(params: Parameters, repeats: int = 3, engine_speed_rpm: float = 6000.0,
                   friction_levels: tuple[float, ...] = (0.07, 0.2), fixed=FIXED_STEPS_S,
                   tolerances=RELATIVE_TOLERANCES, paper_run_s: float | None = None,
                   other_tolerances=OTHER_ESTIMATE_TOLERANCES) -> list[WorkPrecisionRow]:
    """Error against cost, fixed step against controlled, on the bench loop at each friction
    level (mu_s = mu_k) and on the paper run, in one run; ``other_tolerances``: rows with the
    error estimate the parameter file does not choose.  Each row runs once for its figures,
    then ``repeats`` - 1 more times in turn with all the others, and keeps its best wall time:
    the shared machine's slow spells fall on every row alike, not on a block of them."""
    rows, again = [], []  # the rows, and how to time each one once more
    for mu in friction_levels:
        case = f"{engine_speed_rpm:.0f} rpm bench loop, mu = {mu:g}"
        friction = {"friction.static_coefficient": mu, "friction.kinetic_coefficient": mu}
        ref = bench_loop(params.with_overrides({**friction, **fixed_steps(REFERENCE_STEP_S)}), engine_speed_rpm)
        for label, controlled, estimate, over in _wp_settings(params, fixed, tolerances, other_tolerances):
            stepped = params.with_overrides({**friction, **over})
            loop = bench_loop(stepped, engine_speed_rpm)
            simulated = loop.result.time_s[-1] - loop.result.time_s[0]
            rows.append(WorkPrecisionRow(case, label, controlled, estimate, loop.area_j / ref.area_j - 1.0,
                                         loop.peak_nm / ref.peak_nm - 1.0,
                                         float(np.abs(loop.torque_nm - ref.torque_nm).max()),
                                         int(loop.result.stats["substeps"]), 1e3 * loop.wall_s, simulated / loop.wall_s))
            again.append((lambda stepped=stepped: bench_loop(stepped, engine_speed_rpm).wall_s, simulated))
    scenario = paper_step(params, paper_run_s)
    ref, _ = timed_run(params.with_overrides(fixed_steps(REFERENCE_STEP_S)), scenario, 1)
    ref_peak = float(ref.damper_torque_pump_side_nm.max())
    for label, controlled, estimate, over in _wp_settings(params, fixed[1:4], tolerances, other_tolerances):
        stepped = params.with_overrides(over)
        result, wall = timed_run(stepped, scenario, 1)
        largest = float(np.abs(result.damper_torque_pump_side_nm - ref.damper_torque_pump_side_nm).max())
        rows.append(WorkPrecisionRow("paper run", label, controlled, estimate, largest / ref_peak,
                                     float(result.damper_torque_pump_side_nm.max()) / ref_peak - 1.0, largest,
                                     int(result.stats["substeps"]), 1e3 * wall, scenario.duration_s / wall))
        again.append((lambda stepped=stepped: timed_run(stepped, scenario, 1)[1], scenario.duration_s))
    for _ in range(max(repeats, 1) - 1):
        for i, (time_once, simulated) in enumerate(again):
            wall = time_once()
            if 1e3 * wall < rows[i].wall_ms:
                rows[i] = replace(rows[i], wall_ms=1e3 * wall, real_time_factor=simulated / wall)
    return rows


def cheapest_within(rows: list[WorkPrecisionRow], case: str, controlled: bool, target: float = TARGET):
    """The cheapest row of ``case`` (fixed steps, or the controlled step with the parameter file's
    estimate) whose error and peak error are within ``target``, or None."""
    fit = [r for r in rows if r.case == case and r.controlled == controlled
           and (r.estimate == "fixed step") != controlled and abs(r.error_rel) <= target
           and abs(r.peak_error_rel) <= target]
    return min(fit, key=lambda r: r.wall_ms) if fit else None


@dataclass(frozen=True)
class GridPoint:
    formulation: str
    engine_speed_rpm: float
    mu_s: float
    mu_k_over_mu_s: float
    area_j: float
    peak_nm: float
    reference_scale: float  # the reference: the loop at this x the tolerance (REFERENCE_SCALE, STRIBECK_REFERENCE_SCALE)
    area_error_rel: float  # default tolerance against the reference
    peak_error_rel: float
    largest_difference_nm: float  # sample by sample against the reference
    tenth_area_rel: float  # default tolerance against 1/10 of it (convergence)
    tenth_largest_difference_nm: float
    substeps: int
    smallest_step_s: float
    real_time_factor: float
    cycles_averaged: int  # 1: the last cycle; else the figures are means over cycles 2.. (a Stribeck drop)
    area_scatter_rel: float  # cycle to cycle, at the default tolerance (standard deviation over mean)
    area_standard_error_rel: float  # of the difference of the two means, default against the reference
    # with a Stribeck drop: 1/100 of the tolerance against the reference, area and peak (nan with a flat curve)
    hundredth_area_rel: float
    hundredth_peak_rel: float

    @property
    def within(self) -> bool:
        return abs(self.area_error_rel) <= TARGET and abs(self.peak_error_rel) <= TARGET

    def as_dict(self) -> dict:  # JSON has no NaN: the flat curve's 1/100 columns become null
        row = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in asdict(self).items()}
        return {**row, "within": self.within}


def grid_point(params: Parameters, formulation: str, engine_speed_rpm: float, mu_s: float,
               mu_k_over_mu_s: float, repeats: int = 1, stribeck_cycles: int = STRIBECK_CYCLES) -> GridPoint:
    """One bench loop of the grid at the default tolerance, 1/10 of it and the reference (1/100
    of it); with a Stribeck drop, the means over cycles 2 to ``stribeck_cycles``, the reference at
    1/1000 of the tolerance and 1/100 of it against that."""
    over = {"arc_spring.formulation": formulation, "friction.static_coefficient": mu_s,
            "friction.kinetic_coefficient": mu_s * mu_k_over_mu_s}
    p = params.with_overrides(over)
    cycles = stribeck_cycles if mu_k_over_mu_s != 1.0 else None
    loop = bench_loop(p, engine_speed_rpm, repeats, cycles)
    tenth = bench_loop(p.with_overrides(tolerance(p, 0.1)), engine_speed_rpm, cycles=cycles)
    hundredth = bench_loop(p.with_overrides(tolerance(p, REFERENCE_SCALE)), engine_speed_rpm, cycles=cycles)
    scale, ref = REFERENCE_SCALE, hundredth
    if cycles is not None:
        scale = STRIBECK_REFERENCE_SCALE
        ref = bench_loop(p.with_overrides(tolerance(p, scale)), engine_speed_rpm, cycles=cycles)
    simulated = loop.result.time_s[-1] - loop.result.time_s[0]
    standard_error = math.hypot(loop.area_standard_error_rel, ref.area_standard_error_rel)
    coarse = (hundredth.area_j / ref.area_j - 1.0, hundredth.peak_nm / ref.peak_nm - 1.0) if cycles else (math.nan,) * 2
    return GridPoint(formulation, engine_speed_rpm, mu_s, mu_k_over_mu_s, loop.area_j, loop.peak_nm, scale,
                     loop.area_j / ref.area_j - 1.0, loop.peak_nm / ref.peak_nm - 1.0,
                     float(np.abs(loop.torque_nm - ref.torque_nm).max()),
                     loop.area_j / tenth.area_j - 1.0, float(np.abs(loop.torque_nm - tenth.torque_nm).max()),
                     int(loop.result.stats["substeps"]), float(loop.result.stats["smallest_step_s"]),
                     simulated / loop.wall_s, loop.cycle_areas_j.size, loop.area_scatter_rel, standard_error, *coarse)


def accuracy_grid(params: Parameters, speeds_rpm=(1000.0, 2000.0, 4000.0, 6000.0), friction_levels=(0.07, 0.2),
                  stribeck_ratios=(1.0, 0.8), formulations=("consistent", "paper"), repeats: int = 1,
                  each=None) -> list[GridPoint]:
    """The grid of bench loops; ``each(point)`` is called as each one is done."""
    points = []
    for formulation in formulations:
        for mu in friction_levels:
            for ratio in stribeck_ratios:
                for rpm in speeds_rpm:
                    point = grid_point(params, formulation, rpm, mu, ratio, repeats)
                    points.append(point)
                    if each is not None:
                        each(point)
    return points


@dataclass(frozen=True)
class RadauCheck:
    formulation: str
    engine_speed_rpm: float
    mu_k_over_mu_s: float
    rtols: tuple[float, ...]
    radau_areas_j: tuple[float, ...]
    radau_wall_s: tuple[float, ...]
    kernel_area_error_rel: tuple[float, ...]  # the default tolerance against each Radau run
    kernel_largest_difference_nm: tuple[float, ...]
    radau_area_change_rel: float  # Radau against itself, loosest to tightest tolerance
    radau_largest_change_nm: float

    def as_dict(self) -> dict:
        return asdict(self)


def radau_check(params: Parameters, formulation: str, engine_speed_rpm: float, mu_k_over_mu_s: float,
                rtols=(1e-6, 1e-7), max_wall_s: float = 300.0) -> RadauCheck | None:
    """The default-tolerance loop against solve_ivp Radau at each of ``rtols`` (None where Radau
    does not finish within ``max_wall_s``)."""
    p = params.with_overrides({"arc_spring.formulation": formulation,
                               "friction.kinetic_coefficient": params["friction.static_coefficient"] * mu_k_over_mu_s})
    scenario = bench_hysteresis(p, rpm_to_rad_per_s(engine_speed_rpm))
    loop = bench_loop(p, engine_speed_rpm)
    areas, walls, errors, diffs, torques = [], [], [], [], []
    for rtol in rtols:
        try:
            ref = solve_bench_reference(p, scenario, rtol=rtol, atol_scale=rtol, max_wall_s=max_wall_s)
        except TimeoutError:
            return None
        rows = last_cycle(ref, scenario.bench.frequency_hz)
        torque = ref.damper_torque_pump_side_nm[rows]
        area = loop_figures(ref.states[0, rows] - ref.states[1, rows], torque, ref.time_s[rows],
                            scenario.bench.frequency_hz).loop_area_j
        areas.append(area)
        walls.append(ref.wall_time_s)
        errors.append(loop.area_j / area - 1.0)
        diffs.append(float(np.abs(loop.torque_nm - torque).max()))
        torques.append(torque)
    return RadauCheck(formulation, engine_speed_rpm, mu_k_over_mu_s, tuple(rtols), tuple(areas), tuple(walls),
                      tuple(errors), tuple(diffs), areas[-1] / areas[0] - 1.0,
                      float(np.abs(torques[-1] - torques[0]).max()))
