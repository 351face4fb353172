"""The controller designed from the plant: a closed-form LQR, the schedule's file, the refusals,
and the designed loop on the nonlinear plant (in process; lockstep in test/ros/test_lockstep.py)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from clutch_damper_ros.control import DrivelineController, demand_profile, run_closed_loop, tip_in_metrics
from clutch_damper_ros.control.design import DesignError, ReducedPlant, design_feedback, design_schedule, load_schedule
from clutch_damper_ros.control.loop_checks import linear_tip_in, loop_margins
from clutch_damper_ros.control.design_report import settling_time_s
from clutch_damper_ros.control.settings import load_controller_settings
from clutch_damper_ros.model import ParameterError


@pytest.fixture(scope="module")
def schedule(params, tmp_path_factory):
    """3rd and 4th gear at the default options, saved as the command writes it."""
    path = tmp_path_factory.mktemp("design") / "schedule.json"
    design_schedule(params, [3, 4], 1e-3).save(path)
    return path


def test_the_lqr_of_a_two_inertia_plant_is_the_closed_form_one():
    # twist th = th_1 - th_2 of two inertias on a spring k: th'' = -w^2 th + u / J_1,
    # w^2 = k (J_1 + J_2) / (J_1 J_2); the damper torque k th weighed as design_feedback does,
    # cost (k th)^2 + r u^2.  The Riccati equation solved by hand, P = [[p1, p2], [p2, p3]]:
    # p2 = (r / b^2)(sqrt(w^4 + q b^2 / r) - w^2), p3 = sqrt(2 p2 r) / b, K = (b / r)(p2, p3)
    j1, j2, k, r = 0.5, 80.0, 4000.0, 0.02
    w2, b, q = k * (j1 + j2) / (j1 * j2), 1.0 / j1, k * k
    p2 = (r / b ** 2) * (math.sqrt(w2 ** 2 + q * b ** 2 / r) - w2)
    p3 = math.sqrt(2.0 * p2 * r) / b
    closed_form = (b / r) * np.array([p2, p3])
    period = 1e-5  # the discrete design tends to the continuous one as the period shrinks
    import scipy.linalg

    cont = np.array([[0.0, 1.0], [-w2, 0.0]])
    zoh = scipy.linalg.expm(np.block([[cont, np.array([[0.0], [b]])], [np.zeros((1, 3))]]) * period)
    reduced = ReducedPlant(zoh[:2, :2], zoh[:2, 2], np.zeros(2), np.zeros((6, 2)), np.array([k, 0.0]), 0.0, 0.0,
                           np.zeros(6), np.zeros(6), np.zeros(2, dtype=bool), np.ones(2, dtype=bool),
                           np.zeros(2, dtype=complex), np.zeros(0))
    # the discrete cost sums per period: the continuous one's r / period over q / period
    gain = design_feedback(reduced, r)
    assert gain == pytest.approx(closed_form, rel=2e-3)


def test_the_schedule_file_round_trips_and_bad_ones_are_refused(schedule, tmp_path):
    loaded = load_schedule(schedule)
    assert sorted(loaded.gears) == [3, 4] and loaded.period_s == 1e-3
    d = loaded.gears[3]
    assert d.measurements == ["engine", "wheels"] and len(d.feedback_gain) == len(d.b)
    (tmp_path / "not_json.json").write_text("{")
    with pytest.raises(DesignError, match="not a readable gain schedule"):
        load_schedule(tmp_path / "not_json.json")
    (tmp_path / "other.json").write_text(json.dumps({"format": "something else"}))
    with pytest.raises(DesignError, match="not a gain schedule"):
        load_schedule(tmp_path / "other.json")
    document = json.loads(schedule.read_text())
    document["gears"]["3"]["feedback_gain"] = document["gears"]["3"]["feedback_gain"][:-1]
    (tmp_path / "cut.json").write_text(json.dumps(document))
    with pytest.raises(DesignError, match="do not fit together"):
        load_schedule(tmp_path / "cut.json")


def test_bad_design_requests_are_refused_with_a_reason(params):
    with pytest.raises(DesignError, match="neutral"):
        design_schedule(params, [0], 1e-3)
    with pytest.raises(DesignError, match="unknown gear 9"):
        design_schedule(params, [9], 1e-3)
    with pytest.raises(DesignError, match="cannot see the car's rolling"):  # the twist speed alone: not observable
        design_schedule(params, [3], 1e-3, measurements=("twist",))
    with pytest.raises(DesignError, match="unknown measurement"):
        design_schedule(params, [3], 1e-3, measurements=("torque",))
    with pytest.raises(DesignError, match="whole number of kernel steps"):
        design_schedule(params, [3], 1.1e-4)


def test_the_controller_loads_the_schedule_in_process_and_in_the_nodes_settings(params, schedule):
    loaded = load_schedule(schedule)
    with pytest.raises(ValueError, match="period of 0.001 s"):
        DrivelineController(params, "designed", 2e-3, schedule=loaded)
    with pytest.raises(ValueError, match="no design for gear"):  # the shift goes to 4th: drop it
        only_third = load_schedule(schedule)
        del only_third.gears[4]
        DrivelineController(params, "designed", 1e-3, profile=demand_profile(params, "tip_in_shift", shift_gear=4),
                            schedule=only_third)
    with pytest.raises(ParameterError, match="needs a gain schedule"):
        load_controller_settings(overrides={"controller": "designed"}).build(params)
    with pytest.raises(ParameterError, match="schedule_file"):
        load_controller_settings(overrides={"controller": "designed", "schedule_file": str(schedule) + ".missing"}) \
            .build(params)
    built = load_controller_settings(overrides={"controller": "designed", "schedule_file": str(schedule)}).build(params)
    assert built.schedule.gears[3].feedback_gain == loaded.gears[3].feedback_gain


def test_the_designed_loop_meets_the_tip_in_targets_and_beats_the_anti_jerk(params, schedule):
    loaded = load_schedule(schedule)
    runs = {law: tip_in_metrics(run_closed_loop(params, DrivelineController(params, law, 1e-3, schedule=loaded), 1, 0.6),
                                0.05, 100.0) for law in ("designed", "anti_jerk")}
    designed, anti_jerk = runs["designed"], runs["anti_jerk"]
    # issue 22's targets (measured: 101.05 N*m, 0.054 s, 0.18 N*m)
    assert designed["peak_damper_torque_nm"] <= 102.0
    assert designed["time_to_90_percent_s"] <= 0.08
    assert designed["residual_peak_to_peak_nm"] <= 0.5
    # offset-free: the observer estimates the road load, its output model has the discarded modes'
    # steady speeds (without them: 99.44 N*m); measured 99.999
    assert abs(designed["final_damper_torque_nm"] - 100.0) < 0.05
    for key in ("peak_damper_torque_nm", "time_to_90_percent_s", "residual_peak_to_peak_nm"):
        assert designed[key] < anti_jerk[key], key


def test_the_linear_prediction_follows_the_nonlinear_loop_in_third(params, schedule):
    design = load_schedule(schedule).gears[3]
    linear = linear_tip_in(design, 0.0, 100.0, 0.05, 0.6)
    run = run_closed_loop(params, DrivelineController(params, "designed", 1e-3, schedule=load_schedule(schedule)), 1, 0.6)
    assert linear.damper_torque_nm.max() == pytest.approx(run.damper_torque_pump_side_nm.max(), rel=0.02)  # 1.0 %
    lin = settling_time_s(linear.time_s, linear.damper_torque_nm, 0.05, 100.0)
    non = settling_time_s(run.time_s, run.damper_torque_pump_side_nm, 0.05, 100.0)
    # measured 0.079 against 0.071 s: 11 %, over the 10 % (doc/closed-loop.md says so)
    assert lin == pytest.approx(non, rel=0.15) and lin > non
    # without coil friction (what the sliding linearisation assumes) the nonlinear loop is the
    # prediction: measured 0.11 N*m at most apart, settling 0.080 against 0.079 s
    bare = params.with_overrides({"friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0})
    frictionless = run_closed_loop(bare, DrivelineController(params, "designed", 1e-3, schedule=load_schedule(schedule)),
                                   1, 0.6).damper_torque_pump_side_nm
    assert np.abs(frictionless - linear.damper_torque_nm).max() < 0.3
    assert settling_time_s(linear.time_s, frictionless, 0.05, 100.0) == pytest.approx(lin, rel=0.03)
    margins = loop_margins(design)
    assert margins["stable"] and margins["gain_margin_up"] > 3.0 and margins["delay_margin_periods"] >= 5


@pytest.mark.parametrize("plant", [
    {},  # the nominal plant; then a soft spring and much friction, where unwinding to 0 stepped 15.9 N*m (open loop 13.5)
    {"arc_spring.rate_n_per_m": 26021.7, "friction.static_coefficient": 0.1031, "friction.kinetic_coefficient": 0.1031,
     "arc_spring.mass_kg": 0.1257, "vehicle.mass_kg": 1367.8, "driveline.tyres.stiffness_nm_per_rad": 10037.6}])
def test_the_shift_makes_no_torque_step_larger_than_the_open_loops(params, schedule, plant):
    loaded = load_schedule(schedule)
    profile = demand_profile(params, "tip_in_shift")
    steps, residual = {}, {}
    for law in ("open_loop", "designed"):
        run = run_closed_loop(params.with_overrides(plant), DrivelineController(params, law, 1e-3, profile=profile,
                                                                                 schedule=loaded), 1, 1.6)
        t, torque = run.time_s, run.damper_torque_pump_side_nm
        steps[law] = float(np.abs(np.diff(torque))[t[1:] >= 0.4].max())
        residual[law] = float(np.ptp(torque[t >= 1.4]))
        if law == "designed":
            w = run.speeds_rad_per_s[-1]
            assert w[2] == pytest.approx(params.overall_ratio(4) * w[3], rel=0.01)  # it ends in 4th (3rd: 33 % off)
    # measured 5.90 against 10.52 and 9.42 against 13.47 N*m; unwound to 0 N*m: 9.97 and 15.9
    assert steps["designed"] <= 0.8 * steps["open_loop"]
    # the observer predicts with the torque the gearbox's ramp applied: 0.022 N*m (with the one sent: 0.247)
    assert residual["designed"] <= 0.1


def test_a_non_finite_applied_torque_is_ignored_by_the_designed_law(params, schedule):
    """The applied torque comes from the plant's message; a NaN there must not poison the
    observer (the command stays what it is without the report, and finite)."""
    from clutch_damper_ros.runs.live import LiveRun

    loaded = load_schedule(schedule)
    speeds = LiveRun(params).body_states()[1].copy()
    commands = {}
    for label, applied in (("none", None), ("nan", math.nan), ("inf", math.inf)):
        controller = DrivelineController(params, "designed", 1e-3, schedule=loaded)
        commands[label] = [controller.step(k * 1_000_000, speeds, applied).engine_torque_nm for k in range(60)]
    assert all(math.isfinite(c) for c in commands["nan"])
    assert commands["nan"] == commands["none"] == commands["inf"]
