"""The friction step's order on one coil against RK4, and its figures at a few points."""

from __future__ import annotations

import numpy as np
import pytest

from clutch_damper_ros.benchmarks.accuracy import TARGET, grid_point
from clutch_damper_ros.benchmarks.friction_step import MU_S, STATE_PARTS, area_order, sliding_coil_error, tolerance_held
from clutch_damper_ros.model import load_parameters


@pytest.mark.parametrize("mu_k", [MU_S, 0.08])
def test_the_midpoint_friction_step_is_an_order_above_the_end_step_while_a_coil_slides(mu_k):
    """The end step holds |N| at the step's start and g at its end velocity: local error h^2
    (first order).  The midpoint step takes both at the middle: h^3 with a flat curve.  With a
    Stribeck drop the bristle's lag behind g(v) is still held (E at the end velocity: backward
    Euler for a stuck bristle), so the order falls as h |v| / g does.  h = 0.2, 0.1, 0.05 ms."""
    steps = (2e-4, 1e-4, 5e-5)
    end = [sliding_coil_error(mu_k, h, "end") for h in steps]
    mid = [sliding_coil_error(mu_k, h, "midpoint") for h in steps]
    for coarse, fine in zip(end, end[1:]):
        assert 3.5 < coarse / fine < 4.5  # measured 3.95, 3.98 (flat) and 3.96, 3.91 (Stribeck)
    assert all(m < e / 20.0 for m, e in zip(mid, end))  # measured 70-239x (flat), 28-45x (Stribeck)
    if mu_k == MU_S:
        assert all(coarse / fine > 6.5 for coarse, fine in zip(mid, mid[1:]))  # measured 7.05, 7.55
    else:
        assert mid[0] / mid[1] > 5.0  # measured 5.46, then 2.43


def test_the_midpoint_step_brings_the_worst_stribeck_grid_point_within_half_a_percent():
    """consistent, 1000 rpm, mu_s 0.2, mu_k 0.8 mu_s, the grid's most stick-slip-bound loop: the
    end step is 0.86 % short of its converged reference (doc/integrator.md's grid), the midpoint
    step within 0.5 % of its own.  Means over cycles 2-6 (the grid's 2-12 cost twice as much)."""
    params = load_parameters()
    points = {step: grid_point(params.with_overrides({"integrator.friction_step": step}), "consistent", 1000.0,
                               0.2, 0.8, stribeck_cycles=6) for step in ("end", "midpoint")}
    end, mid = points["end"], points["midpoint"]
    assert mid.reference_scale == end.reference_scale == 1e-3 and mid.cycles_averaged == 5
    assert not end.within and end.area_error_rel < -TARGET  # measured -0.86 %
    assert mid.within  # measured -0.42 % on area, +0.12 % on peak
    assert 0.0 < mid.area_standard_error_rel < 0.003  # measured 0.16 %: the -0.42 % is not a draw
    # the two references, different steps at 1/1000 of the tolerance, agree
    assert abs(mid.area_j / (1 + mid.area_error_rel) / (end.area_j / (1 + end.area_error_rel)) - 1) < 0.003


def test_the_midpoint_step_takes_a_flat_loop_closer_to_its_converged_area_at_every_tolerance():
    """1000 rpm, mu_s 0.2, flat curve, at 1, 0.3 and 0.1 x the tolerance against 1/1000 of it:
    the end step is 0.07-0.15 % short, the midpoint step 0.003-0.010 % (doc/integrator.md)."""
    params = load_parameters().with_overrides({"friction.static_coefficient": 0.2})
    end, mid = (area_order(params, step, 1000.0, 1.0) for step in ("end", "midpoint"))
    assert end.scales == mid.scales == (1.0, 0.3, 0.1) and len(mid.area_errors_rel) == 3
    assert mid.substeps[0] < mid.substeps[1] < mid.substeps[2]
    assert abs(mid.reference_area_j / end.reference_area_j - 1) < 2e-4  # the references agree
    assert all(abs(m) < abs(e) / 4 for m, e in zip(mid.area_errors_rel, end.area_errors_rel))
    assert max(abs(e) for e in end.area_errors_rel) < TARGET


def test_the_midpoint_step_holds_the_paper_run_s_tolerance_where_the_end_step_lets_the_held_load_through():
    """Grid step by grid step against a run at 1e-4 x the tolerance from the same state: with
    |N_i| held at the step's start (end) the coils' displacements miss the tolerance in the
    first swing, where |N_i| grows and the estimate, which does not see the held load, lets it
    through; taken at the middle (midpoint, the paper run's curve is flat, so N_i is all that
    differs) the tolerance holds almost everywhere (doc/integrator.md)."""
    params = load_parameters()
    end, mid = (tolerance_held(params, "paper", step) for step in ("end", "midpoint"))
    assert end.ratios.size == mid.ratios.size == 300 and np.all(np.isfinite(end.ratios))
    assert end.ratios[60:].min() > 0.0  # after the step at 50 ms every grid step has an error
    over = end.ratios > 1.0
    assert end.over() > 0.05  # measured 12.7 % (38 grid steps, up to 2.41)
    displaced = np.bincount(end.largest_in[over], minlength=len(STATE_PARTS))[STATE_PARTS.index("element displacement")]
    assert displaced > 0.8 * over.sum()  # measured 36 of 38
    assert np.all((np.nonzero(over)[0] >= 60) & (np.nonzero(over)[0] < 110) | (np.nonzero(over)[0] > 260))
    assert mid.over() < 0.03 and np.median(mid.ratios) < np.median(end.ratios) / 2  # 1.3 %; 0.095 against 0.304
    # a grid step of one substep: its estimate and its error are the same substep's
    for r, low, high in ((end, 5.0, np.inf), (mid, 0.5, 3.0)):  # measured x14.5 and x1.20
        one = (r.substeps_per_step == 1) & (r.estimates >= 0.01)
        assert one[60:].sum() > 80 and low < np.median(r.ratios[one] / r.estimates[one]) < high
