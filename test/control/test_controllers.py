"""The controllers and the two-inertia reduction, checked against the full model and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from clutch_damper_ros.control import DrivelineController, demand_profile, run_closed_loop, tip_in_metrics, \
    two_inertia_driveline
from clutch_damper_ros.control.settings import load_controller_settings
from clutch_damper_ros.model import ParameterError
from clutch_damper_ros.model.parameters import DEFAULT_CONFIG


@pytest.fixture(scope="module")
def raw():
    """The parameter file's values as written, not through the package's derived quantities."""
    tree = yaml.safe_load(DEFAULT_CONFIG.read_text())["clutch_damper"]["ros__parameters"]
    return tree


def test_the_reduction_from_the_parameter_file(params, raw):
    m = two_inertia_driveline(params, 3)
    g = raw["gears"]["ratios"][2] * raw["gears"]["final_drive_ratio"]
    stage = raw["driveline"]
    springs = raw["arc_spring"]["count"] * raw["arc_spring"]["mass_kg"] * raw["arc_spring"]["radius_m"] ** 2
    pump = stage["engine"]["inertia_kg_m2"] + stage["flywheel"]["inertia_kg_m2"] + stage["disc"]["inertia_kg_m2"]
    j1 = g * g * (pump + stage["hub"]["inertia_kg_m2"] + stage["gearbox"]["inertia_kg_m2"] + springs)
    j2 = raw["vehicle"]["mass_kg"] * raw["vehicle"]["tyre_radius_m"] ** 2 + 2 * stage["wheels"]["inertia_kg_m2"]
    k_td = raw["arc_spring"]["count"] * raw["arc_spring"]["radius_m"] ** 2 * raw["arc_spring"]["rate_n_per_m"]
    k = 1 / (1 / (g * g * k_td) + 1 / (g * g * stage["input_shaft"]["stiffness_nm_per_rad"])
             + 1 / (2 * stage["drive_shafts"]["stiffness_nm_per_rad"]) + 1 / (2 * stage["tyres"]["stiffness_nm_per_rad"]))
    assert (m.engine_side_inertia_kg_m2, m.vehicle_side_inertia_kg_m2) == (pytest.approx(j1, rel=1e-12),
                                                                           pytest.approx(j2, rel=1e-12))
    mu = j1 * j2 / (j1 + j2)
    assert m.shuffle_rad_per_s == pytest.approx(math.sqrt(k / mu), rel=1e-12)
    # the feedback's added damping G K J2/(J1+J2) is zeta times the critical 2 sqrt(k mu)
    zeta = 0.5
    assert g * m.twist_feedback_gain(zeta) * j2 / (j1 + j2) == pytest.approx(2 * zeta * math.sqrt(k * mu), rel=1e-12)


def test_the_inertia_compensation_is_what_the_full_model_loses_to_the_engine(params):
    """Open loop, steady acceleration: the damper carries the demand over the compensation factor."""
    run = run_closed_loop(params, DrivelineController(params, "open_loop", 1e-3), 1, 1.2)
    late = run.time_s >= 0.8
    carried = run.damper_torque_pump_side_nm[late].mean()
    expected = 100.0 / two_inertia_driveline(params, 3).inertia_compensation
    assert carried == pytest.approx(expected, rel=5e-3)  # the shuffle left is ~ +-1 N*m about it


def test_feedback_damps_the_shuffle_and_shaping_alone_does_not(params):
    """Against open loop on the tip-in: the twist feedback cuts the residual oscillation by 10x."""
    runs = {law: tip_in_metrics(run_closed_loop(params, DrivelineController(params, law, 1e-3), 1, 0.6), 0.05, 100.0)
            for law in ("open_loop", "feedback", "shaping", "anti_jerk")}
    assert runs["feedback"]["residual_peak_to_peak_nm"] < 0.1 * runs["open_loop"]["residual_peak_to_peak_nm"]
    assert runs["anti_jerk"]["residual_peak_to_peak_nm"] < 0.1 * runs["open_loop"]["residual_peak_to_peak_nm"]
    assert runs["shaping"]["residual_peak_to_peak_nm"] > 0.5 * runs["open_loop"]["residual_peak_to_peak_nm"]
    assert runs["feedback"]["final_damper_torque_nm"] == pytest.approx(runs["open_loop"]["final_damper_torque_nm"], abs=1.0)
    assert runs["anti_jerk"]["final_damper_torque_nm"] == pytest.approx(100.0, abs=0.5)  # the feedforward


def test_profiles_commands_and_limits(params):
    tip_in = demand_profile(params, "tip_in")
    assert [(s.time_s, s.engine_torque_nm, s.gear) for s in tip_in.steps] == [(0.0, 0.0, 3), (0.05, 100.0, 3)]
    shift = demand_profile(params, "tip_in_shift", 0.4, 4)
    assert shift.at(0.45).gear == 4 and shift.at(0.2).gear == 3 and shift.at(0.2).engine_torque_nm == 100.0
    with pytest.raises(ValueError, match="unknown gear"):
        demand_profile(params, "tip_in_shift", 0.4, 9)
    c = DrivelineController(params, "feedback", 1e-3)
    speeds = np.zeros(6)
    speeds[0] = 1e6  # an absurd twist speed: the command stays within the actuator's limit
    assert c.step(100_000_000, speeds).engine_torque_nm == -params["max_engine_torque_nm"]
    with pytest.raises(ValueError, match="unknown controller"):
        DrivelineController(params, "pid", 1e-3)


def test_the_controller_file_is_validated(tmp_path):
    assert load_controller_settings()["controller"] == "anti_jerk"
    bad = tmp_path / "controller.yaml"
    bad.write_text(DEFAULT_CONFIG.with_name("controller.yaml").read_text().replace("damping_ratio: 0.7071",
                                                                                      "damping_ratio: -1"))
    with pytest.raises(ParameterError, match="damping_ratio"):
        load_controller_settings(bad)
    bad.write_text("driveline_controller:\n  ros__parameters:\n    controler: anti_jerk\n")
    with pytest.raises(ParameterError, match="did you mean 'controller'"):
        load_controller_settings(bad)
