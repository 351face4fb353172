"""The quasi-static characteristic (analyses/characteristic.py) of the dual-mass flywheel
(config/dmf.yaml) against its closed forms: the stage rates n_s R^2 k and n_s R^2 k + k_2, the knee
at the free angle, the solid angle at the end stop; and the DMF's resonance against idle."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from clutch_damper_ros.analyses.characteristic import characteristic, stage_rates
from clutch_damper_ros.analyses.linear import damper_mode, operating_point, variant_parameters, vehicle_speed_for
from clutch_damper_ros.model.parameters import DEFAULT_CONFIG, load_parameters

DMF = DEFAULT_CONFIG.parent / "dmf.yaml"


@pytest.fixture(scope="module")
def dmf():
    return load_parameters(DMF)


def test_the_dmf_set_is_a_primary_and_a_secondary_of_the_recommended_ratio(dmf):
    line = dmf.driveline
    secondary, disc = line.bodies[:2]  # the damper's output, then the rigid disc after the clutch
    assert line.clutch_after_damper and (secondary.name, disc.name) == ("secondary_flywheel", "disc")
    primary = dmf["driveline.primary_flywheel.inertia_kg_m2"]
    assert 0.7 <= primary / dmf["driveline.secondary_flywheel.inertia_kg_m2"] <= 1.1  # Shock and Vibration 2019
    assert line.pump_inertia_kg_m2 == pytest.approx(dmf["driveline.engine.inertia_kg_m2"] + primary)


def test_a_slow_stroke_shows_the_configured_stage_rates_knee_and_end_stop(dmf):
    found = characteristic(dmf)
    k = dmf["arc_spring.count"] * dmf["arc_spring.radius_m"] ** 2 * dmf["arc_spring.rate_n_per_m"]
    assert stage_rates(dmf) == [k, k + dmf["inner_damper.stiffness_nm_per_rad"]]
    for got, want in zip(found.rates, found.configured, strict=True):
        assert got == pytest.approx(want, rel=0.01)  # measured +0.20 %, +0.04 %
    assert abs(math.degrees(found.knee_rad - dmf["inner_damper.engage_angle_rad"])) < 0.2  # measured 0.01 deg
    assert abs(math.degrees(found.solid_rad - dmf["end_stop.angle_rad"])) < 0.2
    assert found.hysteresis_nm > 0.0  # the redirection force's friction, even at 100 rpm


def test_a_stroke_with_one_stage_and_no_stop_has_one_rate(dmf):
    single = dmf.with_overrides({"inner_damper.enabled": False, "end_stop.enabled": False})
    found = characteristic(single)
    assert len(found.rates) == 1 and math.isnan(found.knee_rad) and math.isnan(found.solid_rad)
    assert found.rates[0] == pytest.approx(stage_rates(single)[0], rel=0.01)


def test_the_dmf_puts_the_dampers_resonance_below_idle_and_below_the_clutch_discs(dmf):
    def second_order_rpm(params):
        quiet = variant_parameters(params.with_overrides({"engine.pulsation": False}), "discrete sliding")
        hz, twist = damper_mode(operating_point(quiet, 3, vehicle_speed_for(quiet, 3, 1000.0), 50.0))
        assert twist > 1.0  # the damper twists more than any body moves
        return hz * 60.0 / 2.0

    dmf_rpm, disc_rpm = second_order_rpm(dmf), second_order_rpm(load_parameters())
    assert dmf_rpm < 0.6 * dmf["engine.idle_speed_rpm"]  # measured 387 rpm (12.9 Hz)
    assert dmf_rpm < disc_rpm  # 500 rpm with the default's soft clutch-disc damper


def test_a_launch_without_a_clutch_stage_is_refused_naming_the_stages():
    rigid = ("driveline.stages=[engine, primary_flywheel, damper, secondary_flywheel, disc, input_shaft, gearbox, "
             "final_drive, drive_shafts, wheels, tyres, vehicle]")
    run = subprocess.run([sys.executable, "-m", "clutch_damper_ros.cli", "simulate", "--scenario", "launch",
                          "--config", str(DMF), "--set", rigid, "--out", "/nonexistent/never-written"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    assert "no stage of kind clutch" in run.stderr and "secondary_flywheel" in run.stderr


@pytest.mark.parametrize("overrides, named", [
    ({"inner_damper.engage_angle_rad": -0.1}, "inner_damper.engage_angle_rad"),  # a negative free angle
    ({"end_stop.angle_rad": 0.4}, "end_stop.angle_rad"),  # solid before the second stage engages
    ({"arc_spring.elements": 0}, "arc_spring.elements"),
])
def test_bad_dmf_values_are_refused_with_the_key_named(dmf, overrides, named):
    from clutch_damper_ros.model.parameters import ParameterError

    with pytest.raises(ParameterError, match=named.replace(".", r"\.")):
        dmf.with_overrides(overrides)
