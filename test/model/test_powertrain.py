"""The 6-DOF powertrain against closed-form answers (doc/model.md s4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from clutch_damper_ros.inputs import paper_step
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.model.simulation import Simulation


def linear_driveline(p, ratio):
    """M, K, C of the conventional-damper powertrain, written from doc/model.md s4 by hand."""
    v = p.values
    inertia = np.diag([(v["driveline.engine.inertia_kg_m2"] + v["driveline.flywheel.inertia_kg_m2"] + v["driveline.disc.inertia_kg_m2"]), v["driveline.hub.inertia_kg_m2"], v["driveline.gearbox.inertia_kg_m2"],
                       v["driveline.wheels.inertia_kg_m2"], v["driveline.wheels.inertia_kg_m2"], p.vehicle_inertia_kg_m2])
    K = np.zeros((6, 6))
    C = np.zeros((6, 6))

    def link(a, b, k, c, ga=1.0):  # element acting on (theta_a / ga - theta_b)
        da = np.zeros(6)
        da[a], da[b] = 1.0 / ga, -1.0
        K[:] += k * np.outer(da, da)
        C[:] += c * np.outer(da, da)

    link(0, 1, v["conventional.stiffness_nm_per_rad"], v["conventional.damping_nms_per_rad"])
    link(1, 2, v["driveline.input_shaft.stiffness_nm_per_rad"], v["driveline.input_shaft.damping_nms_per_rad"])
    for wheel in (3, 4):
        link(2, wheel, v["driveline.drive_shafts.stiffness_nm_per_rad"], v["driveline.drive_shafts.damping_nms_per_rad"], ratio)
        link(wheel, 5, v["driveline.tyres.stiffness_nm_per_rad"], v["driveline.tyres.damping_nms_per_rad"])
    return inertia, K, C


def exact_step_response(p, times, step_time, torque, w0):
    """x(t) of M x'' + C x' + K x = e_pump T_e(t) by the matrix exponential (exact)."""
    ratio = p.overall_ratio(p["paper_step.gear"])
    M, K, C = linear_driveline(p, ratio)
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((6, 6)), np.eye(6)], [-Minv @ K, -Minv @ C]])
    B = np.concatenate([np.zeros(6), Minv[:, 0]])
    aug = np.zeros((13, 13))
    aug[:12, :12] = A
    aug[:12, 12] = B
    x0 = np.concatenate([np.zeros(6), w0])
    x_step = (expm(aug * step_time) @ np.concatenate([x0, [0.0]]))[:12]
    out = []
    for t in times:
        if t <= step_time:
            out.append((expm(aug * t) @ np.concatenate([x0, [0.0]]))[:12])
        else:
            out.append((expm(aug * (t - step_time)) @ np.concatenate([x_step, [torque]]))[:12])
    return np.array(out)


def test_conventional_model_matches_the_exact_linear_solution_to_second_order(params):
    p = params.with_overrides({"damper.model": "conventional"})
    scenario = paper_step(p, 0.3)
    ratio = p.overall_ratio(p["paper_step.gear"])
    w_c = p["paper_step.initial_vehicle_speed_m_per_s"] / p["vehicle.tyre_radius_m"]
    w0 = np.array([ratio * w_c] * 3 + [w_c] * 3)
    errors = []
    for h in (2e-4, 1e-4):
        q = p.with_overrides({"integrator.time_step_s": h})
        r = run_scenario(q, scenario, record_interval_s=2e-3)
        exact = exact_step_response(q, r.time_s, p["paper_step.step_time_s"], p["paper_step.engine_torque_after_nm"], w0)
        k, c = p["conventional.stiffness_nm_per_rad"], p["conventional.damping_nms_per_rad"]
        torque = k * (exact[:, 0] - exact[:, 1]) + c * (exact[:, 6] - exact[:, 7])
        errors.append(np.abs(r.damper_torque_pump_side_nm - torque).max())
        assert np.abs(r.speeds_rad_per_s - exact[:, 6:]).max() < 1e-2
    assert errors[1] < 0.05  # N*m, on a 140 N*m peak
    assert 3.0 < errors[0] / errors[1] < 5.0  # second order: halving h quarters the error


def test_steady_rolling_with_zero_torque_stays_steady(params):
    p = params.with_overrides({"paper_step.engine_torque_after_nm": 0.0})
    r = run_scenario(p, paper_step(p, 0.5), record_interval_s=1e-3)
    assert np.ptp(r.speeds_rad_per_s, axis=0).max() < 1e-9
    assert np.abs(r.windup_rad).max() < 1e-12
    assert np.abs(r.element_displacement_m).max() < 1e-12
    assert np.abs(r.damper_torque_pump_side_nm).max() < 1e-7  # round-off only


def test_initial_state_is_40_kmh_in_third(params):
    sim = Simulation(params)
    sim.set_rolling(40 / 3.6, 3)
    J = params.elements
    wheel = 40 / 3.6 / params["vehicle.tyre_radius_m"]
    assert sim.v[J + 3] == pytest.approx(wheel) and sim.v[J + 4] == pytest.approx(wheel)
    assert sim.v[0] * 30 / np.pi == pytest.approx(wheel * 6.654 * 30 / np.pi, rel=1e-4)  # 2354 rpm
    assert np.all(sim.v[1:J + 1] == 0.0) and np.all(sim.z == 0.0)


def _inertia_at_wheels(p):
    """Every inertia referred to the wheels, as if the driveline were rigid."""
    v = p.values
    engine_side = (v["driveline.engine.inertia_kg_m2"] + v["driveline.flywheel.inertia_kg_m2"] + v["driveline.disc.inertia_kg_m2"]) + v["driveline.hub.inertia_kg_m2"] + v["driveline.gearbox.inertia_kg_m2"]
    engine_side += v["arc_spring.count"] * v["arc_spring.mass_kg"] * v["arc_spring.radius_m"] ** 2
    return p.vehicle_inertia_kg_m2 + 2 * v["driveline.wheels.inertia_kg_m2"] + engine_side * p.overall_ratio(v["paper_step.gear"]) ** 2


@pytest.mark.parametrize("key, value, force_per_weight", [
    ("road.rolling_resistance_coefficient", 0.012, 0.012),
    ("road.grade_rad", 0.05, np.sin(0.05)),
])
def test_road_load_decelerates_the_car_as_a_rigid_body_would(params, key, value, force_per_weight):
    p = params.with_overrides({key: value, "paper_step.engine_torque_after_nm": 0.0})
    r = run_scenario(p, paper_step(p, 2.0), record_interval_s=1e-2)
    v = p.values
    weight = v["vehicle.mass_kg"] * v["road.gravity_m_per_s2"]
    decel = force_per_weight * weight * v["vehicle.tyre_radius_m"] / _inertia_at_wheels(p)  # rad/s^2
    assert r.speeds_rad_per_s[0, 5] - r.speeds_rad_per_s[-1, 5] == pytest.approx(decel * 2.0, rel=0.01)
    assert r.ledger["road_work_j"][-1] > 0.0


def test_gear_change_keeps_the_drive_shaft_wind_up(params):
    sim = Simulation(params)
    sim.set_rolling(40 / 3.6, 3)
    sim.engine_torque_nm = 60.0
    sim.advance(2000)
    J = params.elements
    from clutch_damper_ros.model.layout import IN_DIFF_OFFSET, IN_OVERALL_RATIO

    def windup():
        diff = sim.q[J + 2] / sim.inputs[IN_OVERALL_RATIO] + sim.inputs[IN_DIFF_OFFSET]
        return diff - sim.q[J + 3]

    before = windup()
    sim.set_gear(4)
    assert windup() == pytest.approx(before, rel=1e-12)
    with pytest.raises(ValueError, match="unknown gear"):
        sim.set_gear(7)


def _quasi_static_rates(p, mean, amplitude):
    """Local torque/wind-up slopes of a slow bench cycle, frictionless: (angles, slopes)."""
    from clutch_damper_ros.inputs import bench_hysteresis

    scenario = bench_hysteresis(p, engine_speed_rad_per_s=100.0, amplitude_rad=amplitude, frequency_hz=0.2,
                                mean_windup_rad=mean, cycles=1)
    r = run_scenario(p, scenario, record_interval_s=1e-3)
    half = r.time_s <= 2.5  # loading half-cycle
    return r.windup_rad[half], np.gradient(r.damper_torque_pump_side_nm[half], r.windup_rad[half])


@pytest.mark.parametrize("model", ["discrete", "conventional"])
def test_inner_damper_and_end_stop_add_their_rates_beyond_their_angles(params, model):
    p = params.with_overrides({
        "damper.model": model, "friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0,
        "conventional.damping_nms_per_rad": 0.0, "inner_damper.enabled": True, "inner_damper.damping_nms_per_rad": 0.0,
        "inner_damper.engage_angle_rad": 0.1, "inner_damper.stiffness_nm_per_rad": 1500.0,
        "end_stop.enabled": True, "end_stop.angle_rad": 0.2, "end_stop.stiffness_nm_per_rad": 5000.0,
    })
    theta, slope = _quasi_static_rates(p, 0.125, 0.125)
    base = p.torsional_rate_nm_per_rad if model == "discrete" else p["conventional.stiffness_nm_per_rad"]
    for lo, hi, expected in ((0.02, 0.09, base), (0.11, 0.19, base + 1500.0), (0.21, 0.245, base + 6500.0)):
        band = (theta > lo) & (theta < hi)
        assert np.median(slope[band]) == pytest.approx(expected, rel=2e-3)


def test_neutral_spins_the_engine_side_up_as_one_body_and_the_car_coasts(params):
    sim = Simulation(params.with_overrides({"damper.model": "conventional"}))
    sim.set_rolling(40 / 3.6, 3)
    sim.set_gear(0)
    J = sim.elements
    w0 = sim.v.copy()
    sim.engine_torque_nm = 50.0
    sim.advance(int(round(1.0 / sim.time_step_s)))
    v = params.values
    engine_side = (v["driveline.engine.inertia_kg_m2"] + v["driveline.flywheel.inertia_kg_m2"] + v["driveline.disc.inertia_kg_m2"]) + v["driveline.hub.inertia_kg_m2"] + v["driveline.gearbox.inertia_kg_m2"]
    mean_gain = ((v["driveline.engine.inertia_kg_m2"] + v["driveline.flywheel.inertia_kg_m2"] + v["driveline.disc.inertia_kg_m2"]) * (sim.v[0] - w0[0]) + v["driveline.hub.inertia_kg_m2"] * (sim.v[J + 1] - w0[J + 1])
                 + v["driveline.gearbox.inertia_kg_m2"] * (sim.v[J + 2] - w0[J + 2])) / engine_side
    assert mean_gain == pytest.approx(50.0 / engine_side * 1.0, rel=1e-6)  # angular momentum T t / I
    assert sim.v[J + 5] == pytest.approx(w0[J + 5], rel=1e-9)  # no torque reaches the wheels


def test_the_firing_harmonics_step_mean_is_the_closed_form_mean_at_a_large_step(params):
    """Issue 21: the torque a step applies is each harmonic's mean over the step's crank travel,
    A [sin(n(theta + w h) + phi) - sin(n theta + phi)] / (n w h); dropping the sinc factor (the
    midpoint value instead) passed every other test."""
    from clutch_damper_ros.model.layout import pack_parameters
    from clutch_damper_ros.model.powertrain import engine_pulsation_torque

    p = pack_parameters(params.with_overrides({"engine.pulsation": True, "engine.orders": [2.0, 4.0],
                                               "engine.amplitudes_nm": [60.0, 20.0], "engine.phases_rad": [0.3, -1.0]}))
    for theta, w, h in ((0.7, 500.0, 2.5e-3), (12.0, 300.0, 1e-3), (-3.0, 628.0, 4e-3)):  # n w h up to 10 rad
        exact = sum(a * (math.sin(n * (theta + w * h) + phi) - math.sin(n * theta + phi)) / (n * w * h)
                    for n, a, phi in ((2.0, 60.0, 0.3), (4.0, 20.0, -1.0)))
        assert engine_pulsation_torque(theta, w, h, p) == pytest.approx(exact, rel=1e-12, abs=1e-12)
    midpoint = 60.0 * math.cos(2.0 * (0.7 + 0.5 * 500.0 * 2.5e-3) + 0.3) + 20.0 * math.cos(4.0 * (0.7 + 0.625) - 1.0)
    assert abs(engine_pulsation_torque(0.7, 500.0, 2.5e-3, p) - midpoint) > 5.0  # the factor matters there


# --- the friction control plate (powertrain.plate_torque, doc/dmf.md) --------------------------
PLATE_T, PLATE_ALPHA, PLATE_K = 15.0, 0.1396, 5000.0  # config/dmf.yaml's


def _plate_loops(stroke: float):
    """Bench loops 0 -> ``stroke`` rad at 100 rpm, 0.2 Hz, the coils frictionless and one stage:
    with the plate, and the same without it."""
    from clutch_damper_ros.inputs.scenarios import bench_hysteresis
    from clutch_damper_ros.model import load_parameters

    base = load_parameters("config/dmf.yaml").with_overrides({
        "friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0, "arc_spring.springs": ["outer"]})
    runs = []
    for on in (True, False):
        p = base.with_overrides({"control_plate.enabled": on})
        runs.append(run_scenario(p, bench_hysteresis(p, engine_speed_rad_per_s=100 * math.pi / 30,
                                                     amplitude_rad=stroke / 2, mean_windup_rad=stroke / 2,
                                                     frequency_hz=0.2, cycles=2)))
    return runs


def test_the_plate_dissipates_twice_its_torque_over_the_stroke_beyond_its_clearance():
    stroke = 0.5
    plate, bare = _plate_loops(stroke)
    last = plate.time_s >= plate.time_s[-1] - 5.0  # the last cycle
    heat = plate.ledger["plate_heat_j"]
    per_cycle = heat[-1] - heat[last][0]
    # each way, it slides over the stroke less its clearance and its elastic range at both ends
    assert per_cycle == pytest.approx(2 * PLATE_T * (stroke - PLATE_ALPHA - 2 * PLATE_T / PLATE_K), rel=2e-3)
    # what it adds to the damper's torque: 0 within the clearance, +-T_p while it slides
    added = plate.damper_torque_pump_side_nm[last] - bare.damper_torque_pump_side_nm[last]
    assert np.abs(added).max() == pytest.approx(PLATE_T, rel=1e-3)
    sliding = np.abs(np.abs(added) - PLATE_T) < 1e-3
    free = np.abs(added) < 1e-3
    assert sliding.mean() > 0.4 and free.mean() > 0.15  # 72 % and 28 % of the travel, less the elastic ends
    # measured 2.5e-7 (5.6e-6 J; 3.6e-6 J without the plate): the plate's kinks are refined
    # (control.substep's EV_PLATE_ERROR), so the step's holding spring never runs far past T_p
    assert np.abs(plate.energy_residual_j()).max() < 1e-6 * plate.ledger["input_work_j"][-1]


def test_a_stroke_within_the_clearance_drags_the_plate_once_then_never():
    stroke = 0.12  # less than the 0.1396 rad clearance
    plate, bare = _plate_loops(stroke)
    # it starts centred on 0: the first stroke drags it by the stroke less half its clearance
    # and its elastic range; from then on the whole stroke lies within its clearance
    heat = plate.ledger["plate_heat_j"]
    assert heat[-1] == pytest.approx(PLATE_T * (stroke - PLATE_ALPHA / 2 - PLATE_T / PLATE_K), rel=1e-9)
    later = plate.time_s > 3.0  # after the first stroke's top (2.5 s)
    assert np.abs(heat[later] - heat[later][0]).max() < 1e-9  # the stroke's top meets the edge again exactly
    # it adds torque only at the top, where the stroke meets it again and loads its tabs (k_p)
    added = plate.damper_torque_pump_side_nm[later] - bare.damper_torque_pump_side_nm[later]
    below_the_edge = plate.windup_rad[later] < stroke - PLATE_T / PLATE_K - 1e-4
    assert np.abs(added[below_the_edge]).max() < 1e-9 and np.abs(added).max() <= PLATE_T * (1 + 1e-9)


@pytest.mark.parametrize("key, value", [("control_plate.clearance_rad", 2.0), ("control_plate.friction_torque_nm", -1.0),
                                        ("control_plate.stiffness_nm_per_rad", 0.0)])
def test_a_plate_that_cannot_work_is_refused_with_the_key_named(key, value):
    from clutch_damper_ros.model import load_parameters
    from clutch_damper_ros.model.parameters import ParameterError

    with pytest.raises(ParameterError, match=key.replace(".", r"\.")):
        load_parameters("config/dmf.yaml", overrides=[f"{key}={value}"])
