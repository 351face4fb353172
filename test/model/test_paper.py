"""The paper's two experiments (doc/model.md s5), checked for what the paper reports."""

from __future__ import annotations

import numpy as np
import pytest

from clutch_damper_ros.analyses.loops import run_loops
from test.conftest import paper_run


def test_overshoot_run_peaks_at_145_nm():
    r = paper_run()
    assert r.stats["peak_damper_torque_nm"] == pytest.approx(145.0, abs=3.0)
    assert 0.05 < r.stats["peak_time_s"] < 0.3
    assert r.damper_torque_pump_side_nm[-1] < r.stats["peak_damper_torque_nm"] - 20.0  # it was an overshoot


def test_speeds_lag_along_the_driveline():
    r = paper_run()
    ratio = r.params.overall_ratio(r.params["paper_step.gear"])
    rise = r.speeds_rad_per_s - r.speeds_rad_per_s[0]
    rise[:, 3:] *= ratio  # wheels and vehicle referred to the engine side
    i = np.searchsorted(r.time_s, 0.07)
    assert rise[i, 0] > rise[i, 1] > rise[i, 2] > max(rise[i, 3], rise[i, 4]) > rise[i, 5] >= 0.0


def _profile_at_peak(r):
    i = int(np.argmax(r.damper_torque_pump_side_nm))
    x = r.element_displacement_m[i]
    x0 = r.params["arc_spring.radius_m"] * r.windup_rad[i]
    linear = x0 * (x.size - np.arange(x.size)) / (x.size + 1)
    return x, x0, linear


def test_element_displacements_are_not_linear_and_the_end_coil_is_partly_inactive():
    x, x0, linear = _profile_at_peak(paper_run())
    J = x.size
    assert np.all(np.diff(np.concatenate(([x0], x, [0.0]))) < 0.0)  # compressed all along
    # the same run without friction: the profile is linear but for the coils' inertia
    xf, xf0, linear_f = _profile_at_peak(paper_run(None, 0.6, None, friction__static_coefficient=0.0,
                                                   friction__kinetic_coefficient=0.0))
    bend = np.abs(x - linear).max() / x0
    bend_frictionless = np.abs(xf - linear_f).max() / xf0
    assert bend > 0.02 and bend > 5 * bend_frictionless
    # the last segment (element J to the turbine plate) carries less than its linear share
    assert x[-1] / (x0 / (J + 1)) < 0.95
    assert abs(xf[-1] / (xf0 / (J + 1)) - 1.0) < 0.01


def test_discrete_loop_is_a_parallelogram_thickening_with_speed_and_the_conventional_an_ellipse(params):
    # the paper's Fig. 9 stroke (0 to 0.3 rad) in the paper's formulation, whose end plates may
    # pull; in the consistent one the loop pinches at w = 0 (test_both_directions.py)
    loops = run_loops(params.with_overrides({"arc_spring.formulation": "paper"}), ["discrete", "conventional"],
                      [1000.0, 2000.0, 4000.0], None, None, None, 2)
    discrete = [loop for loop in loops if loop["model"] == "discrete"]
    conventional = [loop for loop in loops if loop["model"] == "conventional"]
    # closer to a parallelogram (1.0) than to an ellipse (0.6); measured 0.92, 0.91, 0.82
    assert all(loop["shape_ratio"] > 0.8 for loop in discrete)
    areas = [loop["loop_area_j"] for loop in discrete]
    assert areas[0] < areas[1] < areas[2]
    w = 2 * np.pi * params["bench.frequency_hz"]
    viscous_area = np.pi * params["conventional.damping_nms_per_rad"] * w * params["bench.amplitude_rad"] ** 2
    for loop in conventional:
        assert loop["shape_ratio"] == pytest.approx(0.6, abs=0.02)
        assert loop["loop_area_j"] == pytest.approx(viscous_area, rel=0.01)
        assert loop["equivalent_stiffness_nm_per_rad"] == pytest.approx(params["conventional.stiffness_nm_per_rad"], rel=0.01)
