"""The error-controlled step (kernel/control.py) against converged solutions and against itself."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.analyses.measures import last_cycle, loop_figures
from clutch_damper_ros.inputs.scenarios import bench_hysteresis, named, paper_step
from clutch_damper_ros.units import rpm_to_rad_per_s
from clutch_damper_ros.model.simulation import Simulation


def tolerance(rtol: float) -> dict:
    """The default's shape at another level: atol (N*m) = 10 x rtol, as rtol 1e-3, atol 0.01."""
    return {"integrator.relative_tolerance": rtol, "integrator.absolute_tolerance_nm": 10.0 * rtol}


@functools.lru_cache(maxsize=None)
def bench_loop(rpm: float, fixed_step_s: float | None = None, rtol: float | None = None, **changes):
    p = load_parameters()
    over = {k.replace("__", "."): v for k, v in changes.items()}
    if fixed_step_s is not None:
        over.update({"integrator.error_control": False, "integrator.time_step_s": fixed_step_s})
    if rtol is not None:
        over.update(tolerance(rtol))
    p = p.with_overrides(over) if over else p
    scenario = bench_hysteresis(p, rpm_to_rad_per_s(rpm))
    result = run_scenario(p, scenario, record_interval_s=1e-3)
    rows = last_cycle(result, scenario.bench.frequency_hz)
    figures = loop_figures(result.windup_rad[rows], result.damper_torque_pump_side_nm[rows], result.time_s[rows],
                           scenario.bench.frequency_hz)
    return figures.loop_area_j, float(result.damper_torque_pump_side_nm.max()), result


def test_the_default_tolerance_gets_the_6000_rpm_loop_that_its_grid_step_misses():
    """Issue 19's case: the 6000 rpm loop, where the old fixed 0.25 ms step was 8 % off, and
    where the 1 ms grid step taken alone is 71 % off."""
    reference, reference_peak, _ = bench_loop(6000.0, fixed_step_s=1e-3 / 128)
    area, peak, result = bench_loop(6000.0)
    assert abs(area / reference - 1.0) < 0.005  # measured 0.04 %
    assert abs(peak / reference_peak - 1.0) < 0.005
    fixed, _, _ = bench_loop(6000.0, fixed_step_s=1e-3)
    assert abs(fixed / reference - 1.0) > 0.05  # the grid step without control: measured 71 %
    stats = result.stats
    assert stats["error_control"] and stats["relative_tolerance"] == 1e-3
    assert stats["substeps"] > result.time_s.size  # it had to subdivide
    assert stats["smallest_step_s"] < 1e-3 / 8


def test_error_falls_with_the_tolerance():
    reference, _, _ = bench_loop(6000.0, fixed_step_s=1e-3 / 128)
    errors = [abs(bench_loop(6000.0, rtol=rtol)[0] / reference - 1.0) for rtol in (1e-2, 1e-3, 1e-4)]
    costs = [bench_loop(6000.0, rtol=rtol)[2].stats["substeps"] for rtol in (1e-2, 1e-3, 1e-4)]
    assert errors[0] > errors[1] > errors[2]  # measured 3.5 %, 0.095 %, 0.026 %
    assert costs[0] < costs[1] < costs[2]


def test_substep_statistics_say_what_the_control_did():
    _, _, result = bench_loop(4000.0)
    stats = result.stats
    assert 0.0 < stats["largest_error_estimate"] <= 1.0  # every accepted step within its tolerance
    assert stats["substeps_at_finest_level_over_tolerance"] == 0.0
    assert stats["substeps_refused"] > 0.0
    assert stats["steps"] == stats["substeps"]
    grid_steps = round(result.time_s[-1] / 1e-3)
    assert 2 <= stats["most_substeps_per_grid_step"] <= 2 ** 13
    assert stats["substeps"] >= 2 * grid_steps
    fixed = bench_loop(4000.0, fixed_step_s=1e-3)[2].stats
    assert not fixed["error_control"] and fixed["substeps"] == grid_steps
    assert np.isnan(fixed["largest_error_estimate"])


@pytest.mark.parametrize("friction_step, coarsening", [("end", "margin"), ("midpoint", "margin"),
                                                       ("end", "by_order")])
def test_runs_repeat_bit_for_bit_and_do_not_depend_on_how_they_are_cut(friction_step, coarsening):
    p = load_parameters().with_overrides({"integrator.friction_step": friction_step,
                                          "integrator.coarsening": coarsening})
    scenario = paper_step(p, 0.12)
    whole = run_scenario(p, scenario, record_interval_s=1e-3)
    again = run_scenario(p, scenario, record_interval_s=1e-3)
    assert np.array_equal(whole.damper_torque_pump_side_nm, again.damper_torque_pump_side_nm)
    assert whole.stats == again.stats
    # the same run a tick at a time, as the node drives it
    sim = Simulation(p)
    sim.set_rolling(scenario.initial_vehicle_speed_m_per_s, scenario.initial_gear)
    buf = sim.record_buffers(200)
    sim.advance(0, buf, 0, True)
    for step in range(120):
        sim.engine_torque_nm = 100.0 if step >= 50 else 0.0
        sim.advance(1, buf, 0, True)
    torque = buf.torque[1:121, 0]
    assert np.array_equal(torque, whole.damper_torque_pump_side_nm[1:121])
    assert sim.statistics()["substeps"] == whole.stats["substeps"]


@pytest.mark.parametrize("formulation, friction_step", [("consistent", "end"), ("paper", "end"),
                                                        ("consistent", "midpoint"), ("paper", "midpoint")])
def test_a_tiny_change_of_the_stroke_changes_the_torque_tinily(formulation, friction_step):
    """Continuity in the inputs: 1e-9 rad more stroke, clear of w = 0, mu_k = mu_s."""
    over = {"arc_spring__formulation": formulation, "integrator__friction_step": friction_step}
    base, _, a = bench_loop(2000.0, bench__mean_windup_rad=0.2, **over)
    moved, _, b = bench_loop(2000.0, bench__mean_windup_rad=0.2 + 1e-9, **over)
    change = np.abs(a.damper_torque_pump_side_nm - b.damper_torque_pump_side_nm).max()
    assert change < 1e-5  # N*m


def test_the_divided_differences_cost_fewer_solves_than_step_doubling_for_the_same_loop():
    """The default estimate takes no extra solve: on the 6000 rpm loop it keeps the doubling's
    accuracy (both within 0.1 % of the converged loop) for fewer solves in all (measured
    26 500 against 37 200 at rtol 1e-3), and counts its own refusals."""
    reference, _, _ = bench_loop(6000.0, fixed_step_s=1e-3 / 128)
    area, _, differences = bench_loop(6000.0)
    doubled_area, _, doubling = bench_loop(6000.0, integrator__error_estimate="step_doubling")
    assert abs(area / reference - 1.0) < 0.001 and abs(doubled_area / reference - 1.0) < 0.001
    solves = {name: r.stats["mean_solves_per_step"] * r.stats["steps"]
              for name, r in (("differences", differences), ("doubling", doubling))}
    assert solves["differences"] < 0.85 * solves["doubling"], solves
    assert differences.stats["error_estimate"] == "divided_differences"
    assert 0 < differences.stats["substeps_by_step_doubling"] < 0.05 * differences.stats["substeps"]
    assert doubling.stats["substeps_by_step_doubling"] == doubling.stats["substeps"]


def test_coarsening_by_order_keeps_the_loop_for_fewer_substeps():
    """integrator.coarsening: by_order doubles the substep where each term of the estimate, grown
    by its order, stays inside the tolerance: the 6000 rpm loop as close to the converged loop
    (measured +0.01 % against the margin's +0.04 %) in fewer substeps (4 515 against 4 948)."""
    reference, reference_peak, _ = bench_loop(6000.0, fixed_step_s=1e-3 / 128)
    area, peak, by_order = bench_loop(6000.0, integrator__coarsening="by_order")
    _, _, margin = bench_loop(6000.0)
    assert abs(area / reference - 1.0) < 0.005 and abs(peak / reference_peak - 1.0) < 0.005
    assert by_order.stats["substeps"] < 0.95 * margin.stats["substeps"]
    assert 0.0 < by_order.stats["largest_error_estimate"] <= 1.0


@pytest.mark.parametrize("scenario", ["paper_step", "engine_start"])
def test_coarsening_by_order_keeps_the_dmf_ledger_closed(scenario):
    """On the DMF (nested springs, the control plate's h^2 term, the clutch on the secondary) the
    energy ledger closes as with the margin (measured 3.3e-7 and 4.2e-6 of the input work,
    margin 2.9e-7 and 4.3e-6) in fewer substeps (979 and 7 701 against 1 117 and 9 120)."""
    runs = {}
    for coarsening in ("margin", "by_order"):
        p = load_parameters("config/dmf.yaml", [f"integrator.coarsening={coarsening}"])
        runs[coarsening] = run_scenario(p, named(p, scenario), record_interval_s=1e-3)
    result = runs["by_order"]
    residual = np.abs(result.energy_residual_j()).max() / result.ledger["input_work_j"][-1]
    assert residual < 1e-5
    assert result.stats["substeps"] < 0.95 * runs["margin"].stats["substeps"]
    assert abs(result.stats["peak_damper_torque_nm"] - runs["margin"].stats["peak_damper_torque_nm"]) < 0.1


def test_a_changed_prescribed_motion_starts_the_history_again():
    """hold_flange_speeds (the damper-only FMU's step) changes the flanges' speeds: differences
    across that jump would measure the jump, not the step's error; the history starts again
    with a step doubling."""
    p = load_parameters()
    sim = Simulation(p)
    sim.set_bench(rpm_to_rad_per_s(2000.0), 0.0, 0.1, 2.0)
    sim.advance(20)
    doubled = sim.statistics()["substeps_by_step_doubling"]
    assert doubled == 2.0  # the first substep only
    sim.hold_flange_speeds(rpm_to_rad_per_s(2000.0) + 5.0, rpm_to_rad_per_s(2000.0))
    sim.advance(20)
    stats = sim.statistics()
    assert stats["substeps_by_step_doubling"] == doubled + 2.0
    assert stats["substeps_at_finest_level_over_tolerance"] == 0.0
    assert stats["smallest_step_s"] > 1e-3 / 2 ** 13  # the 5 rad/s jump's transient resolved above the floor


@pytest.mark.parametrize("settings, measured", [
    ([], None),
    # session 8's default, which a bag of then carries or gets (ADDED_KEYS): its figure (140 073)
    # within 5 %.  The chattering coast amplifies the kernel's last bits (a change of fastmath
    # contraction once gave 131 796), so an exact count would guard the bits, not the control
    (["integrator.relative_to=damper_torque", "integrator.hold_at_zero_windup=substep",
      "integrator.bristle_estimate=second_difference", "integrator.friction_tolerance=1e-6",
      "integrator.friction_step=end"], 140_073),
])
def test_substeps_where_the_windup_sits_at_zero_are_kept_at_the_kink_level(settings, measured):
    """The drive cycle's coast: the friction-held spring sits at zero wind-up, where its ends
    change flange edges and no step converges (control.KINK_LEVEL).  The substeps crossing it
    are kept at H / 4 and counted, and so are the rest of their grid step's, instead of 256 per
    ms at the finest levels (1 040 733 substeps to 34 s, session 8).  Between crossings the
    bristle term refines the chatter's jumps (about 39 substeps per ms of the coast)."""
    from clutch_damper_ros.inputs.scenarios import from_profile

    p = load_parameters(overrides=["road.rolling_resistance_coefficient=0.012", "road.drag_area_m2=0.65", *settings])
    result = run_scenario(p, from_profile(p, "drive_cycle_3rd", 31.0), record_interval_s=1e-3)
    stats = result.stats
    assert stats["substeps_kept_at_zero_windup_over_tolerance"] > 100
    if measured is None:
        assert stats["substeps"] < 100_000  # measured 72 777 (42 923 with bristle_estimate: second_difference)
    else:
        assert abs(stats["substeps"] - measured) < 0.05 * measured, stats["substeps"]
    assert stats["largest_error_estimate"] <= 1.0  # the others still within their tolerance
    assert np.isfinite(result.damper_torque_pump_side_nm).all()
