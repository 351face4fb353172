"""The coil chain without friction against closed forms (doc/model.md s1, s6.3), and its scalar pieces."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clutch_damper_ros.inputs import bench_hysteresis
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.analyses.measures import last_cycle, loop_figures
from clutch_damper_ros.model.arc_spring import half_angle_cos_sin, normal_force, segment_force


def _static_torque(p, windup):
    """Closed form: a frictionless chain at rest carries equal forces in equal segments.

    Paper (doc/model.md s1): T = n_s R k_spring R w.  Consistent (s6): each of the J + 1 chords spans
    beta - |w| / (J + 1) and presses with k_c (l0 - l), the flange takes R cos(delta/2) of it.
    """
    ns, R = p["arc_spring.count"], p["arc_spring.radius_m"]
    J = p["arc_spring.elements"]
    k_spring = p["arc_spring.rate_n_per_m"]
    if p["arc_spring.formulation"] == "paper":
        return ns * R * R * k_spring * windup
    beta = p["arc_spring.arc_angle_rad"] / J
    k_chord = (J + 1) * k_spring / np.cos(beta / 2) ** 2
    delta = beta - np.abs(windup) / (J + 1)
    force = k_chord * 2 * R * (np.sin(beta / 2) - np.sin(delta / 2))
    return np.sign(windup) * ns * R * np.cos(delta / 2) * force


@pytest.mark.parametrize("formulation,elements", [("paper", 1), ("paper", 10), ("paper", 40),
                                                  ("consistent", 1), ("consistent", 10), ("consistent", 40)])
def test_frictionless_chain_follows_its_closed_form_static_curve(params, formulation, elements):
    p = params.with_overrides({"arc_spring.formulation": formulation, "arc_spring.elements": elements,
                               "friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0})
    # quasi-static: 0.2 Hz wind-up, far below the first coil mode (229 Hz at J = 10)
    scenario = bench_hysteresis(p, engine_speed_rad_per_s=200.0, amplitude_rad=0.1, frequency_hz=0.2,
                                mean_windup_rad=0.12, cycles=1)
    r = run_scenario(p, scenario, record_interval_s=1e-3)
    rows = last_cycle(r, 0.2)
    windup, torque = r.windup_rad[rows], r.damper_torque_pump_side_nm[rows]
    expected = _static_torque(p, windup)
    k_td = p["arc_spring.count"] * p["arc_spring.radius_m"] ** 2 * p["arc_spring.rate_n_per_m"]
    # what is left is the coil damping (2 N*s/m per spring, at 0.2 Hz) and the coils' inertia
    assert np.abs(torque - expected).max() < 1e-3 * k_td * 0.1
    figures = loop_figures(windup, torque, r.time_s[rows], 0.2)
    assert abs(figures.loop_area_j) < 1e-3 * k_td * 0.1**2
    if formulation == "consistent" and elements >= 10:  # small spans: the small-angle rate is k_td
        assert (_static_torque(p, 1e-4) / 1e-4) == pytest.approx(k_td, rel=1e-6)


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
