"""The quasi-static characteristic (analyses/characteristic.py) of the dual-mass flywheel
(config/dmf.yaml) against its closed forms: the stage rates n_s R^2 k and n_s R^2 (k + k_inner), the
knee at the inner spring's free angle, the solid angle at the end stop; and the DMF's resonance against idle."""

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
    inner = dmf.nested_springs[0]  # arc_spring.inner, its own chain of coils
    scale = dmf["arc_spring.count"] * dmf["arc_spring.radius_m"] ** 2
    k = scale * dmf["arc_spring.rate_n_per_m"]
    assert stage_rates(dmf) == pytest.approx([k, k + scale * inner.rate_n_per_m], rel=1e-12)
    # the coils' friction off: the elastic rates of both chains, and the knee where the inner
    # spring's ends reach both flanges
    smooth = characteristic(dmf.with_overrides({"friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0}))
    for got, want in zip(smooth.rates, smooth.configured, strict=True):
        assert got == pytest.approx(want, rel=0.002)  # measured +0.04 %, +0.06 %
    assert abs(math.degrees(smooth.knee_rad - inner.free_angle_rad)) < 0.02  # measured 0.002 deg
    assert abs(math.degrees(smooth.solid_rad - dmf["end_stop.angle_rad"])) < 0.2
    # with it: the inner spring's radial load presses the outer coils onto the channel, more of
    # them stick, and the second stage reads stiffer (doc/dmf.md)
    found = characteristic(dmf)
    assert found.rates[0] == pytest.approx(found.configured[0], rel=0.01)  # measured +0.22 %
    assert 1.0 < found.rates[1] / found.configured[1] < 1.02  # measured +1.2 %
    assert abs(math.degrees(found.knee_rad - inner.free_angle_rad)) < 0.2  # measured 0.14 deg
    assert abs(math.degrees(found.solid_rad - dmf["end_stop.angle_rad"])) < 0.2
    assert found.hysteresis_nm > smooth.hysteresis_nm  # the redirection force's friction, even at 100 rpm


def test_a_three_stage_spring_follows_from_the_same_description(dmf):
    # a third spring nested in the inner one, engaging at 42 deg: its rate added beyond there
    three = dmf.with_overrides({"arc_spring.springs": ["outer", "inner", "core"], "arc_spring.core.elements": 24,
                                "arc_spring.core.free_angle_rad": math.radians(42.0), "arc_spring.core.mass_kg": 0.06,
                                "arc_spring.core.rate_n_per_m": 20000.0, "arc_spring.core.damping_ns_per_m": 2.0,
                                "friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0})
    assert three.state_elements == 36 + 30 + 24
    found = characteristic(three)
    assert len(found.rates) == 3
    for got, want in zip(found.rates, found.configured, strict=True):
        assert got == pytest.approx(want, rel=0.005)
    for knee, free in zip(found.knees_rad, found.free_angles_rad, strict=True):
        assert abs(math.degrees(knee - free)) < 0.05


def test_a_stroke_with_one_stage_and_no_stop_has_one_rate(dmf):
    single = dmf.with_overrides({"arc_spring.springs": ["outer"], "end_stop.enabled": False})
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
    ({"arc_spring.inner.free_angle_rad": -0.1}, "arc_spring.inner.free_angle_rad"),  # a negative free angle
    ({"arc_spring.inner.free_angle_rad": 3.0}, "arc_spring.inner.free_angle_rad"),  # beyond the outer spring
    ({"inner_damper.engage_angle_rad": -0.1}, "inner_damper.engage_angle_rad"),  # the lumped stage's
    ({"end_stop.angle_rad": 0.4}, "end_stop.angle_rad"),  # solid before the second stage engages
    ({"arc_spring.elements": 0}, "arc_spring.elements"),
    ({"arc_spring.inner.elements": 0}, "arc_spring.inner.elements"),
    ({"arc_spring.springs": ["outer", "inner", "core"]}, "arc_spring.core.elements"),  # a spring without its values
    ({"arc_spring.springs": ["outer", "inner", "inner"]}, "arc_spring.springs"),
    ({"arc_spring.springs": ["outer", "radius_m"]}, "arc_spring.springs"),  # an outer spring's key as a name
    ({"arc_spring.formulation": "paper"}, "arc_spring.springs"),  # nested ends are unilateral: consistent only
    ({"control_plate.clearance_rad": 2.0}, "control_plate.clearance_rad"),  # beyond the travel
])
def test_bad_dmf_values_are_refused_with_the_key_named(dmf, overrides, named):
    from clutch_damper_ros.model.parameters import ParameterError

    with pytest.raises(ParameterError, match=named.replace(".", r"\.")):
        dmf.with_overrides(overrides)
