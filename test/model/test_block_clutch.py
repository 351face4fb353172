"""The clutch after the damper (config/dmf.yaml's, on the secondary) against its closed forms
(INSTALLATIONS.md, doc/model.md s8): computed here from the formulas (capacity mu F r_eff z from
the file's numbers, momentum, J w / T_c, J w^2 / 2), not from model/block_clutch.py's functions."""

from __future__ import annotations

import numpy as np
import pytest

from clutch_damper_ros.inputs.scenarios import Scenario, TorqueStep, named
from clutch_damper_ros.model.block_clutch import BlockClutch
from clutch_damper_ros.model.clutch import clutch_for
from clutch_damper_ros.model.parameters import ParameterError, load_parameters
from clutch_damper_ros.model.simulation import Result, Simulation
from clutch_damper_ros.runs.runner import ScenarioRun
from test.model.test_clutch import ENGAGEMENT, MU, lock_errors_with_a_capacity_rising_with_slip, slipping_run

CAPACITY = MU * 1250.0 * 0.1013 * 2  # 75.98 N*m: the same clutch.* as test_clutch's (ENGAGEMENT 0.3, MU 0.3)
STAGES = ["engine", "primary_flywheel", "damper", "secondary_flywheel", "clutch", "disc", "input_shaft", "gearbox",
          "final_drive", "drive_shafts", "wheels", "tyres", "vehicle"]
RIGID = "driveline.stages=[" + ", ".join(s for s in STAGES if s != "clutch") + "]"  # secondary + disc one body


def _stages(stages) -> str:
    return "driveline.stages=[" + ", ".join(stages) + "]"


def _dmf(**extra):
    overrides = {"clutch.friction_coefficient": [MU, MU]}
    overrides.update(extra)
    return load_parameters("config/dmf.yaml", overrides=[f"{k}={v}" for k, v in overrides.items()])


def _slipping(params, engine_speed, engine_torque, seconds):
    """In neutral, the disc and gearbox at rest, the engine, damper and secondary at
    ``engine_speed``, the clutch at ENGAGEMENT slipping; ``engine_torque`` held (no engine
    model: no drag).  The Result and the clutch."""
    sim = Simulation(params)
    sim.start(Scenario("slip", seconds, initial_gear=0))
    assert isinstance(clutch_for(sim, None), BlockClutch)
    clutch = BlockClutch(sim, engagement=ENGAGEMENT)
    return slipping_run(sim, clutch, engine_speed, engine_torque, seconds), clutch


def _momenta(r: Result, params) -> tuple[np.ndarray, np.ndarray]:
    """Angular momentum (kg m^2/s) before the clutch (engine and primary, both springs' coils, secondary) and
    after it (disc, gearbox), from the recorded speeds."""
    d = "driveline."
    R = params["arc_spring.radius_m"]
    # each coil's mass, both springs of each chain: the outer spring's, then the inner spring's
    coils = params["arc_spring.count"] * np.concatenate(
        [np.full(params.elements, params["arc_spring.mass_kg"] / params.elements)]
        + [np.full(spring.elements, spring.mass_kg / spring.elements) for spring in params.nested_springs])
    w = r.speeds_rad_per_s  # pump, secondary, disc, gearbox ...
    absolute = r.element_velocity_m_per_s + R * w[:, 1:2]
    before = ((params[d + "engine.inertia_kg_m2"] + params[d + "primary_flywheel.inertia_kg_m2"]) * w[:, 0]
              + R * absolute @ coils + params[d + "secondary_flywheel.inertia_kg_m2"] * w[:, 1])
    after = params[d + "disc.inertia_kg_m2"] * w[:, 2] + params[d + "gearbox.inertia_kg_m2"] * w[:, 3]
    return before, after


def test_the_dmf_stage_list_puts_the_clutch_between_the_secondary_and_the_disc():
    driveline = load_parameters("config/dmf.yaml").driveline
    assert driveline.clutch == "clutch" and driveline.clutch_after_damper
    assert driveline.engine_side_inertia_kg_m2 == driveline.pump_inertia_kg_m2 == pytest.approx(0.125)
    assert [b.name for b in driveline.bodies[:3]] == ["secondary_flywheel", "disc", "gearbox"]
    assert all(1 not in (link.upstream, link.downstream) or link.name == "input_shaft" for link in driveline.links)
    assert not any(0 in (link.upstream, link.downstream) for link in driveline.links)


def test_slipping_at_constant_capacity_moves_both_sides_as_newton_says():
    params = _dmf()
    T_e = 40.0
    r, clutch = _slipping(params, 150.0, T_e, 0.05)  # it locks after about 0.07 s
    assert clutch.log.locks == [] and np.all(r.clutch_locked == 0.0)
    before, after = _momenta(r, params)
    t = r.time_s
    # neutral, no load: the clutch torque is the only torque on the disc side, T_e - T_c the
    # only one on the engine side
    assert np.allclose(np.diff(after) / np.diff(t), CAPACITY, rtol=1e-9, atol=0.0)
    assert np.allclose(np.diff(before) / np.diff(t), T_e - CAPACITY, rtol=1e-9, atol=0.0)
    assert np.allclose(r.clutch_torque_nm, CAPACITY, rtol=1e-12)
    slip = r.speeds_rad_per_s[:, 1] - r.speeds_rad_per_s[:, 2]
    assert np.array_equal(r.clutch_slip_rad_per_s, slip) and slip.min() > 10.0


def test_half_the_work_goes_into_heat_and_the_lock_comes_at_j_w_over_t_c():
    # a secondary so heavy that it holds its speed; the disc side one inertia J (the gearbox
    # 1e-6 kg m^2), no damping on the input shaft
    J, w = 0.1, 100.0
    params = _dmf(**{"driveline.secondary_flywheel.inertia_kg_m2": 1.0e7, "driveline.disc.inertia_kg_m2": J,
                     "driveline.gearbox.inertia_kg_m2": 1e-6, "driveline.input_shaft.damping_nms_per_rad": 0.0})
    r, clutch = _slipping(params, w, 0.0, 0.3)
    assert len(clutch.log.locks) == 1 and clutch.log.unlocks == []
    assert clutch.log.locks[0] == pytest.approx(J * w / CAPACITY, rel=5e-3)
    heat = r.ledger["clutch_heat_j"][-1]
    assert heat == pytest.approx(0.5 * J * w * w, rel=5e-3)
    assert heat == pytest.approx(0.5 * J * r.speeds_rad_per_s[-1, 2] ** 2, rel=5e-3)
    after_lock = r.time_s > clutch.log.locks[0] + 1e-3
    assert np.all(r.clutch_locked[after_lock] == 1.0)
    assert np.array_equal(r.speeds_rad_per_s[after_lock, 1], r.speeds_rad_per_s[after_lock, 2])


@pytest.mark.parametrize("friction_step, fall", [("end", 2.0), ("midpoint", 4.0)])
def test_a_capacity_that_rises_with_slip_locks_at_its_closed_form_at_the_step_s_order(friction_step, fall):
    """As test_clutch's: first order with mu_c at the start slip, second at the mean slip."""
    bench = {"driveline.secondary_flywheel.inertia_kg_m2": 1.0e7, "driveline.disc.inertia_kg_m2": 0.1,
             "driveline.gearbox.inertia_kg_m2": 1e-6, "driveline.input_shaft.damping_nms_per_rad": 0.0}
    errors = lock_errors_with_a_capacity_rising_with_slip(  # the disc and the gearbox
        _slipping, lambda **o: _dmf(**bench, **o), 0.1 + 1e-6, friction_step)
    assert errors[0] / errors[1] == pytest.approx(fall, rel=0.1)
    assert abs(errors[0]) < (1e-6 if friction_step == "midpoint" else 1e-3)


def test_the_dmf_launch_slips_once_locks_once_and_closes_the_ledger():
    params = load_parameters("config/dmf.yaml")
    run = ScenarioRun(params, named(params, "launch"), chunk_s=0.5)
    r = Result.concatenate(list(run.chunks()))
    assert len(run.clutch.log.locks) == 1 and run.clutch.log.unlocks == []
    heat = r.ledger["clutch_heat_j"]
    assert heat[-1] > 500.0 and np.all(np.diff(heat) >= -1e-9)
    assert np.abs(r.energy_residual_j()).max() < 1e-6 * r.ledger["input_work_j"][-1]
    slipping = r.clutch_locked == 0.0
    assert np.all(r.clutch_slip_rad_per_s[~slipping] == 0.0)
    assert r.clutch_slip_rad_per_s[slipping].min() > 0.0  # the secondary ahead of the disc until the lock
    assert run.engine.state == "running"


def test_locked_it_is_the_rigid_secondary_and_disc_to_a_nanonewton_metre():
    # the same tip-in with the secondary and the disc one body (no clutch stage)
    params = load_parameters("config/dmf.yaml")
    rigid = params.with_overrides([RIGID])
    a = Result.concatenate(list(ScenarioRun(params, named(params, "paper_step")).chunks()))
    b = Result.concatenate(list(ScenarioRun(rigid, named(rigid, "paper_step")).chunks()))
    assert np.abs(a.damper_torque_turbine_side_nm - b.damper_torque_turbine_side_nm).max() < 1e-7
    assert np.array_equal(a.speeds_rad_per_s[:, 1], a.speeds_rad_per_s[:, 2])  # the disc is the secondary
    assert np.all(a.clutch_locked == 1.0)


def test_a_clutch_that_cannot_hold_a_torque_step_lets_go_where_the_rigid_run_needs_more():
    params = _dmf(**{"clutch.clamp_load_n": "[0.0, 0.0, 500.0, 1500.0]"})  # 91 N*m closed (mu 0.3)
    scenario = Scenario("step", 0.3, initial_vehicle_speed_m_per_s=10.0, initial_gear=3,
                        steps=(TorqueStep(0.0, 0.0, 3), TorqueStep(0.05, 150.0, 3)))
    run = ScenarioRun(params, scenario, chunk_s=1.0)
    r = Result.concatenate(list(run.chunks()))
    rigid_params = params.with_overrides([RIGID])
    rigid = Result.concatenate(list(ScenarioRun(rigid_params, scenario).chunks()))
    # what the clutch would pass in the rigid run: the disc side's share of the secondary's
    # torque less the secondary's share of the input shaft's
    j0, j1 = params["driveline.secondary_flywheel.inertia_kg_m2"], params["driveline.disc.inertia_kg_m2"]
    k, c = params["driveline.input_shaft.stiffness_nm_per_rad"], params["driveline.input_shaft.damping_nms_per_rad"]
    angle, speed = rigid.angles_rad, rigid.speeds_rad_per_s
    shaft = k * (angle[:, 1] - angle[:, 2]) + c * (speed[:, 1] - speed[:, 2])
    needed = (j1 * rigid.damper_torque_turbine_side_nm + j0 * shaft) / (j0 + j1)
    capacity = 0.3 * 1500 * 0.1013 * 2
    first = rigid.time_s[np.argmax(needed > capacity)]
    assert run.clutch.log.unlocks == [pytest.approx(first, abs=1e-9)] and 0.05 < first < 0.1
    before = r.time_s < first
    assert np.abs(r.damper_torque_turbine_side_nm[before] - rigid.damper_torque_turbine_side_nm[before]).max() < 1e-7
    assert np.abs(r.clutch_torque_nm[before] - needed[before]).max() < 1e-6
    assert np.abs(r.clutch_torque_nm).max() <= capacity * (1 + 1e-9)
    assert np.abs(r.energy_residual_j()).max() < 1e-6 * r.ledger["input_work_j"][-1]


@pytest.mark.parametrize("stages, says", [
    (["engine", "primary_flywheel", "damper", "secondary_flywheel", "input_shaft", "disc", "clutch", "hub", "shaft2"],
     "follow the damper's output inertia"),
    (["engine", "primary_flywheel", "damper", "secondary_flywheel", "clutch", "input_shaft"], "followed by an inertia"),
    (["engine", "primary_flywheel", "damper", "secondary_flywheel", "clutch", "disc", "gearbox"], "inertia of its own"),
])
def test_a_clutch_after_the_damper_where_it_cannot_sit_is_refused_with_the_key_named(stages, says):
    rest = ["final_drive", "drive_shafts", "wheels", "tyres", "vehicle"]
    if "gearbox" not in stages:
        rest = ["gearbox"] + rest
    extra = {"driveline.hub.kind": "inertia", "driveline.hub.inertia_kg_m2": 0.01, "driveline.shaft2.kind": "shaft",
             "driveline.shaft2.stiffness_nm_per_rad": 8000.0, "driveline.shaft2.damping_nms_per_rad": 1.0}
    overrides = [_stages(stages + rest)] + [f"{k}={v}" for k, v in extra.items() if k.split(".")[1] in stages]
    with pytest.raises(ParameterError, match=r"driveline\.stages.*" + says):
        load_parameters("config/dmf.yaml", overrides=overrides)


def test_two_clutches_are_refused():
    stages = ["engine", "clutch0", "primary_flywheel", "damper", "secondary_flywheel", "clutch", "disc"]
    rest = ["input_shaft", "gearbox", "final_drive", "drive_shafts", "wheels", "tyres", "vehicle"]
    with pytest.raises(ParameterError, match=r"driveline\.stages.*second clutch"):
        load_parameters("config/dmf.yaml", overrides=[_stages(stages + rest), "driveline.clutch0.kind=clutch"])


def test_a_racing_start_revs_the_engine_before_the_clutch_bites_and_locks_once():
    params = load_parameters("config/dmf.yaml").with_overrides(
        {"launch.pedal": 1.0, "launch.pedal_time_s": 0.1, "launch.clutch_delay_s": 0.2, "launch.clutch_time_s": 0.1})
    scenario = named(params, "launch", 1.0)
    assert scenario.engagement_at(0.399) == 0.0 and scenario.engagement_at(0.45) == pytest.approx(0.5)
    run = ScenarioRun(params, scenario, chunk_s=1.0)
    r = Result.concatenate(list(run.chunks()))
    bite = r.time_s <= 0.41  # the clamp load is 0 below engagement 0.1 (clutch.*)
    assert np.all(r.speeds_rad_per_s[bite, 2] == 0.0)  # the disc and the car at rest until it bites
    assert r.crank_speed_rad_per_s[bite][-1] > 2000 * np.pi / 30  # revved against an open clutch
    assert len(run.clutch.log.locks) == 1 and run.clutch.log.unlocks == []
    assert np.abs(r.energy_residual_j()).max() < 1e-6 * r.ledger["input_work_j"][-1]
