"""The accuracy benchmark's pieces at a few points (the full grid is `clutch-damper bench --accuracy-grid`)."""

from __future__ import annotations

import math

import pytest

from clutch_damper_ros.benchmarks.accuracy import TARGET, cheapest_within, grid_point, radau_check, work_precision
from clutch_damper_ros.model import load_parameters


@pytest.mark.parametrize("formulation, rpm, mu", [("consistent", 2000.0, 0.07), ("paper", 6000.0, 0.2)])
def test_grid_points_at_the_default_tolerance_are_within_half_a_percent_of_a_hundredth_of_it(formulation, rpm, mu):
    point = grid_point(load_parameters(), formulation, rpm, mu, 1.0)
    assert point.reference_scale == 1e-2 and math.isnan(point.hundredth_area_rel)
    assert point.as_dict()["hundredth_area_rel"] is None  # --json writes null, not NaN
    assert point.within  # measured 0.01 % and 0.02 % on area, 0.000 % on peak
    assert abs(point.tenth_area_rel) < TARGET
    assert point.substeps > 0 and 0.0 < point.smallest_step_s <= 1e-3 and point.real_time_factor > 0.0


def test_a_stribeck_grid_point_compares_means_over_cycles_with_their_scatter():
    """With a Stribeck drop one cycle's area scatters from cycle to cycle (the stick-slip is
    irregular), so the grid compares means over cycles 2.. and reports the scatter; and 1/100 of
    the tolerance has not converged there, so the reference is 1/1000 of it."""
    point = grid_point(load_parameters(), "consistent", 1000.0, 0.07, 0.8, stribeck_cycles=6)
    assert point.cycles_averaged == 5
    assert 0.0 < point.area_scatter_rel < 0.02  # measured 0.10 % over cycles 2-6
    assert 0.0 < point.area_standard_error_rel < 0.02  # measured 0.11 %
    assert point.reference_scale == 1e-3
    assert 0.0 < abs(point.hundredth_area_rel) < 0.02  # 1/100 against 1/1000: measured -0.13 %
    assert point.within  # measured -0.27 % (area) and -0.10 % (peak) against 1/1000 over cycles 2-6


def test_a_bench_loop_agrees_with_radau_and_radau_with_itself_where_the_curve_is_flat():
    params = load_parameters().with_overrides({"bench.cycles": 2})
    check = radau_check(params, "consistent", 1000.0, 1.0, rtols=(1e-6,), max_wall_s=120.0)
    assert check is not None  # Radau finishes (measured 4 s)
    assert abs(check.kernel_area_error_rel[0]) < 0.002  # measured 0.009 %
    assert check.kernel_largest_difference_nm[0] < 0.5  # measured 0.21 N*m


def test_work_precision_rows_carry_error_and_cost_for_both_kinds_of_stepping():
    rows = work_precision(load_parameters(), repeats=1, friction_levels=(0.07,), fixed=(1e-3, 2.5e-4),
                          tolerances=(1e-3,), paper_run_s=0.2, other_tolerances=(1e-3,))
    cases = {r.case for r in rows}
    assert cases == {"6000 rpm bench loop, mu = 0.07", "paper run"}
    bench = [r for r in rows if r.case.startswith("6000")]
    assert [r.stepping for r in bench] == ["fixed 1 ms", "fixed 0.25 ms", "controlled rtol 0.001", "doubling rtol 0.001"]
    assert [r.estimate for r in bench] == ["fixed step", "fixed step", "divided_differences", "step_doubling"]
    assert all(math.isfinite(r.error_rel) and r.wall_ms > 0.0 and r.substeps > 0 for r in rows)
    assert abs(bench[0].error_rel) > 0.05  # the grid step alone misses the loop
    controlled = cheapest_within(rows, "6000 rpm bench loop, mu = 0.07", True)
    assert controlled is not None and controlled.stepping == "controlled rtol 0.001"
    assert bench[2].substeps > bench[0].substeps  # it subdivided where the fixed grid step could not
