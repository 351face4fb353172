"""The coil chain without friction: its static rate is n_s R^2 k_spring for any J (MODEL.md s1)."""

from __future__ import annotations

import math

import pytest

from clutch_damper_ros.model import bench_hysteresis, run_scenario
from clutch_damper_ros.model.analysis import last_cycle, loop_figures
from clutch_damper_ros.model.arc_spring import half_angle_cos_sin, normal_force, segment_force


@pytest.mark.parametrize("elements", [1, 10, 40])
def test_frictionless_chain_static_rate_is_ns_r2_k(params, elements):
    p = params.with_overrides({"arc_spring.elements": elements, "friction.static_coefficient": 0.0,
                               "friction.kinetic_coefficient": 0.0})
    # quasi-static: 0.2 Hz wind-up, far below the first coil mode (229 Hz at J = 10)
    scenario = bench_hysteresis(p, engine_speed_rad_per_s=200.0, amplitude_rad=0.1, frequency_hz=0.2,
                                mean_windup_rad=0.12, cycles=1)
    r = run_scenario(p, scenario, record_interval_s=1e-3)
    rows = last_cycle(r, 0.2)
    figures = loop_figures(r.windup_rad[rows], r.damper_torque_pump_side_nm[rows], r.time_s[rows], 0.2)
    expected = p["arc_spring.count"] * p["arc_spring.radius_m"] ** 2 * p["arc_spring.rate_n_per_m"]
    assert figures.equivalent_stiffness_nm_per_rad == pytest.approx(expected, rel=2e-4)
    assert abs(figures.loop_area_j) < 1e-3 * expected * 0.1**2  # nothing dissipated but coil damping


def test_half_angle_series_matches_cos_sin():
    beta, radius = 0.2443, 0.09
    for x_before, x_after in ((0.0, 0.0), (0.004, -0.003), (0.02, -0.03), (0.01, -0.05)):
        c, s = half_angle_cos_sin(x_before, x_after, 0.25 / radius, math.cos(beta / 2), math.sin(beta / 2))
        gamma = beta + (x_after - x_before) / (2 * radius)
        assert c == pytest.approx(math.cos(gamma / 2), abs=1e-13)
        assert s == pytest.approx(math.sin(gamma / 2), abs=1e-13)


def test_normal_force_terms():
    # centrifugal only, then compression pushing outward, then tension pulling to the inner guide
    assert normal_force(0.012, 1 / 0.09, 0.09 * 200.0, 0.0, 0.1, 0.0, 0.0) == pytest.approx(0.012 * 0.09 * 200.0**2)
    assert normal_force(0.012, 1 / 0.09, 0.0, 0.0, 0.1, 300.0, 300.0) == pytest.approx(60.0)
    assert normal_force(0.012, 1 / 0.09, 0.0, 0.0, 0.1, -300.0, -300.0) < 0.0
    assert segment_force(0.003, 0.001, 0.1, 0.0, 1000.0, 2.0) == pytest.approx(2.0 + 0.2)
