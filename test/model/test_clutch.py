"""The friction clutch against its closed forms (INSTALLATIONS.md, doc/model.md s8).

The closed forms are computed here from their formulas (capacity mu F r_eff z from the file's
numbers, momentum, J w / T_c, J w^2 / 2), not from model/clutch.py's functions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clutch_damper_ros.inputs.scenarios import Scenario, TorqueStep, named
from clutch_damper_ros.model.clutch import Clutch, clutch_for
from clutch_damper_ros.model.parameters import ParameterError, load_parameters
from clutch_damper_ros.model.simulation import Result, Simulation
from clutch_damper_ros.runs.runner import ScenarioRun

MU = 0.3  # flat mu_c(slip) for the closed forms: the capacity does not move with the slip
ENGAGEMENT = 0.3  # clamp load 1250 N, halfway between the file's (0.1, 0 N) and (0.5, 2500 N)
CAPACITY = MU * 1250.0 * 0.1013 * 2  # 75.98 N*m


# the default stages without the clutch: the pump one body whatever the torque
NO_CLUTCH = ("driveline.stages=[engine, flywheel, disc, damper, hub, input_shaft, gearbox, final_drive, drive_shafts, "
             "wheels, tyres, vehicle]")


def _params(**extra):
    overrides = {"clutch.friction_coefficient": [MU, MU]}
    overrides.update(extra)
    return load_parameters(overrides=[f"{k}={v}" for k, v in overrides.items()])


def _slipping(params, engine_speed, engine_torque, seconds, gear=0):
    """The output side at rest in ``gear``, the engine at ``engine_speed``, the clutch at
    ENGAGEMENT slipping; ``engine_torque`` held (no engine model: no drag).  The Result and
    the clutch."""
    sim = Simulation(params)
    sim.start(Scenario("slip", seconds, initial_gear=gear))
    clutch = Clutch(sim, engagement=ENGAGEMENT)
    return slipping_run(sim, clutch, engine_speed, engine_torque, seconds), clutch, sim


def slipping_run(sim, clutch, engine_speed, engine_torque, seconds) -> Result:
    """``clutch`` slipping from ``engine_speed`` at ENGAGEMENT for ``seconds``, a tick at a time."""
    clutch.slip_from(engine_speed)
    n = int(round(seconds / sim.time_step_s))
    buf = sim.record_buffers(n + 2)
    for k in range(n):
        clutch.tick(engine_torque, ENGAGEMENT, 1, buf, 1, record_last=(k == n - 1))
    return buf.to_result(sim, "slip", 0.0)


def _output_momentum(r: Result, params) -> np.ndarray:
    """Angular momentum of everything after the clutch in neutral: disc, coils, hub and input
    shaft, gearbox (kg m^2/s), from the recorded speeds."""
    J_d = params["driveline.disc.inertia_kg_m2"]
    R = params["arc_spring.radius_m"]
    coils = params["arc_spring.count"] * params["arc_spring.mass_kg"] / params.elements
    w_t = r.speeds_rad_per_s[:, 1]
    absolute = r.element_velocity_m_per_s + R * w_t[:, None]
    return (J_d * r.speeds_rad_per_s[:, 0] + coils * R * absolute.sum(axis=1)
            + params["driveline.hub.inertia_kg_m2"] * w_t + params["driveline.gearbox.inertia_kg_m2"] * r.speeds_rad_per_s[:, 2])


def test_slipping_at_constant_capacity_accelerates_both_sides_as_newton_says():
    params = _params()
    T_e = 40.0
    r, clutch, _ = _slipping(params, 150.0, T_e, 0.1)
    assert clutch.log.locks == [] and np.all(r.clutch_locked == 0.0)
    J_e = params.driveline.engine_side_inertia_kg_m2
    t = r.time_s
    engine_accel = np.diff(r.crank_speed_rad_per_s) / np.diff(t)
    assert np.allclose(engine_accel, (T_e - CAPACITY) / J_e, rtol=1e-9, atol=0.0)
    # the output side: the clutch torque is the only external torque on it (neutral, no load)
    momentum_rate = np.diff(_output_momentum(r, params)) / np.diff(t)
    assert np.allclose(momentum_rate, CAPACITY, rtol=1e-9, atol=0.0)
    assert np.allclose(r.clutch_torque_nm, CAPACITY, rtol=1e-12)


# the bench: an engine side so heavy that it holds its speed; the output side one inertia
# J = the disc's 0.1 kg m^2 (the rest 1e-6 kg m^2 and 1e-6 of its momentum), no load, no damping
ONE_INERTIA_BENCH = {"driveline.engine.inertia_kg_m2": 1.0e7, "driveline.disc.inertia_kg_m2": 0.1,
                     "driveline.hub.inertia_kg_m2": 1e-6, "driveline.gearbox.inertia_kg_m2": 1e-6,
                     "damper.model": "conventional", "conventional.damping_nms_per_rad": 0.0,
                     "driveline.input_shaft.damping_nms_per_rad": 0.0}


def test_half_the_work_goes_into_heat_and_the_lock_comes_at_j_w_over_t_c():
    J, w = 0.1, 100.0
    params = _params(**ONE_INERTIA_BENCH)
    r, clutch, _ = _slipping(params, w, 0.0, 0.3)
    assert len(clutch.log.locks) == 1 and clutch.log.unlocks == []
    assert clutch.log.locks[0] == pytest.approx(J * w / CAPACITY, rel=5e-3)
    heat = r.ledger["clutch_heat_j"][-1]
    assert heat == pytest.approx(0.5 * J * w * w, rel=5e-3)
    kinetic_gained = 0.5 * J * r.speeds_rad_per_s[-1, 0] ** 2
    assert heat == pytest.approx(kinetic_gained, rel=5e-3)
    assert np.all(r.clutch_locked[r.time_s > clutch.log.locks[0] + 1e-3] == 1.0)


def lock_errors_with_a_capacity_rising_with_slip(slipping, params_for, inertia_kg_m2, friction_step):
    """The lock's error (s) at grid steps of 1 and 0.5 ms, mu_c from 0.15 at no slip to 0.45 at
    100 rad/s, from 100 rad/s: J ds/dt = -(C0 + C1 s) locks at t = J / C1 ln(1 + C1 s0 / C0).
    ``slipping(params, w, T_e, seconds)`` runs it, ``params_for(**overrides)`` makes the bench."""
    w, face = 100.0, 1250.0 * 0.1013 * 2
    c0, c1 = 0.15 * face, 0.30 / 100.0 * face
    exact = inertia_kg_m2 / c1 * math.log(1.0 + c1 * w / c0)
    errors = []
    for h in (1e-3, 5e-4):
        params = params_for(**{"clutch.friction_coefficient": [0.15, 0.45], "integrator.time_step_s": h,
                               "integrator.friction_step": friction_step})
        clutch = slipping(params, w, 0.0, 0.2)[1]
        assert len(clutch.log.locks) == 1
        errors.append(clutch.log.locks[0] - exact)
    return errors


@pytest.mark.parametrize("friction_step, fall", [("end", 2.0), ("midpoint", 4.0)])
def test_a_capacity_that_rises_with_slip_locks_at_its_closed_form_at_the_step_s_order(friction_step, fall):
    """mu_c at the step's start slip (friction_step: end) is of first order in the grid step:
    -0.55 ms at 1 ms, halving with it; at the step's mean slip (midpoint) of second order:
    -0.35 us at 1 ms, a quarter with each halving."""
    errors = lock_errors_with_a_capacity_rising_with_slip(  # the disc, the hub and the gearbox
        _slipping, lambda **o: _params(**ONE_INERTIA_BENCH, **o), 0.1 + 2e-6, friction_step)
    assert errors[0] / errors[1] == pytest.approx(fall, rel=0.1)
    assert abs(errors[0]) < (1e-6 if friction_step == "midpoint" else 1e-3)


def test_the_default_launch_books_the_engine_work_and_closes_the_ledger():
    params = load_parameters()
    run = ScenarioRun(params, named(params, "launch"), chunk_s=0.5)
    r = Result.concatenate(list(run.chunks()))
    assert len(run.clutch.log.locks) == 1 and run.clutch.log.unlocks == []  # exactly one lock event
    heat = r.ledger["clutch_heat_j"]
    assert heat[-1] > 500.0 and np.all(np.diff(heat) >= -1e-9)
    residual = np.abs(r.energy_residual_j()).max()
    assert residual < 1e-6 * r.ledger["input_work_j"][-1]
    slipping = r.clutch_locked == 0.0
    assert np.all(np.abs(r.clutch_slip_rad_per_s[~slipping]) == 0.0)
    assert r.clutch_slip_rad_per_s[slipping].min() > 0.0  # the engine ahead of the disc until the lock


def test_locked_at_ninety_percent_of_capacity_for_ten_seconds_does_not_creep():
    # in neutral, the engine torque ramped to where the torque that keeps the clutch locked is
    # 0.9 of its capacity, then held: the output side accelerates with the engine, for 10 s
    params = _params(**{"conventional.damping_nms_per_rad": 5.0, "damper.model": "conventional"})
    sim = Simulation(params)
    sim.start(Scenario("locked", 10.0, initial_gear=0, initial_engine_speed_rad_per_s=80.0))
    clutch = Clutch(sim, engagement=ENGAGEMENT)
    J_total = params.driveline.inertia_to_gearbox_kg_m2()  # no coils
    J_e = params.driveline.engine_side_inertia_kg_m2
    T_e = 0.9 * CAPACITY / (1.0 - J_e / J_total)  # the output side's share of T_e: (J_total - J_e) / J_total
    buf = sim.record_buffers(10_002)
    for k in range(10_000):
        clutch.tick(min(1.0, k / 1000.0) * T_e, ENGAGEMENT, 1, buf, 1, record_last=(k == 9_999))
    r = buf.to_result(sim, "locked", 0.0)
    assert clutch.log.unlocks == [] and np.all(r.clutch_locked == 1.0)
    assert np.abs(r.clutch_slip_rad_per_s).max() <= 1e-6
    held = r.time_s > 2.0
    assert r.clutch_torque_nm[held] == pytest.approx(0.9 * CAPACITY, rel=2e-3)
    assert r.crank_speed_rad_per_s[-1] > 80.0 + 9.0 * T_e / J_total


def test_a_release_of_a_tenth_of_a_second_without_pedal_stalls_the_engine():
    params = load_parameters()
    run = ScenarioRun(params, named(params, "stall"), chunk_s=0.5)
    list(run.chunks())
    assert run.engine.state == "stalled" and len(run.engine.log.stalls) == 1
    slow = params.with_overrides(["stall.clutch_time_s=1.5"])
    run = ScenarioRun(slow, named(slow, "stall"), chunk_s=0.5)
    list(run.chunks())
    assert run.engine.state == "running" and run.engine.log.stalls == []


def test_the_paper_run_is_the_same_with_the_clutch_locked_as_without_it():
    with_clutch = load_parameters()
    without = with_clutch.with_overrides([NO_CLUTCH])
    a = Result.concatenate(list(ScenarioRun(with_clutch, named(with_clutch, "paper_step")).chunks()))
    b = Result.concatenate(list(ScenarioRun(without, named(without, "paper_step")).chunks()))
    assert np.array_equal(a.damper_torque_pump_side_nm, b.damper_torque_pump_side_nm)
    assert np.array_equal(a.speeds_rad_per_s, b.speeds_rad_per_s)
    assert a.damper_torque_pump_side_nm.max() == pytest.approx(144.99, abs=0.01)


def test_a_clutch_that_cannot_hold_a_torque_step_slips_in_the_fast_path_too():
    # a profile-free torque step in gear beyond the capacity: the kernel stops at the grid point
    params = load_parameters(overrides=["clutch.clamp_load_n=[0.0, 0.0, 500.0, 1500.0]"])  # 82 N*m closed
    scenario = Scenario("step", 0.3, initial_vehicle_speed_m_per_s=10.0, initial_gear=3,
                        steps=(TorqueStep(0.0, 0.0, 3), TorqueStep(0.05, 150.0, 3)))
    run = ScenarioRun(params, scenario, chunk_s=1.0)
    r = Result.concatenate(list(run.chunks()))
    # where it lets go: the first grid point where the same run without a clutch needs more
    rigid = Result.concatenate(list(ScenarioRun(params.with_overrides([NO_CLUTCH]), scenario).chunks()))
    share = params.driveline.disc_inertia_kg_m2 / params.driveline.pump_inertia_kg_m2
    needed = share * rigid.engine_torque_nm + (1.0 - share) * rigid.damper_torque_pump_side_nm
    first = rigid.time_s[np.argmax(needed > 0.27 * 1500 * 0.1013 * 2)]
    assert run.clutch.log.unlocks == [pytest.approx(first, abs=1e-9)] and 0.05 < first < 0.1
    assert np.array_equal(r.damper_torque_pump_side_nm[r.time_s < first], rigid.damper_torque_pump_side_nm[rigid.time_s < first])
    assert r.time_s.size == 301 and np.all(np.diff(r.time_s) > 0)
    assert np.abs(r.clutch_torque_nm).max() <= 0.27 * 1500 * 0.1013 * 2 * 1.12  # mu rises to 0.30 with slip
    assert np.abs(r.energy_residual_j()).max() < 1e-6 * r.ledger["input_work_j"][-1]


@pytest.mark.parametrize("key, value, named_", [
    ("clutch.engagement", "[0.0, 0.5, 0.4, 1.0]", "clutch.engagement"),
    ("clutch.clamp_load_n", "[0.0, 10.0]", "clutch.clamp_load_n"),
    ("driveline.disc.inertia_kg_m2", "0.0", "driveline.disc.inertia_kg_m2"),
    ("driveline.stages", "[engine, flywheel, disc, clutch, damper, hub, input_shaft, gearbox, final_drive, drive_shafts, "
     "wheels, tyres, vehicle]", "driveline.stages"),
    ("clutch.friction_coefficient", "[0.3, -0.1]", "clutch.friction_coefficient"),
])
def test_a_clutch_that_does_not_close_is_refused_at_load_with_the_key_named(key, value, named_):
    with pytest.raises(ParameterError, match=named_.replace(".", r"\.")):
        load_parameters(overrides=[f"{key}={value}"])


def test_no_clutch_without_its_stage_and_none_on_the_bench():
    params = load_parameters()
    sim = Simulation(params)
    assert clutch_for(sim, named(params, "hysteresis")) is None
    off = params.with_overrides([NO_CLUTCH])
    assert clutch_for(Simulation(off), named(off, "paper_step")) is None


def test_the_lock_moves_continuously_with_the_inputs_not_by_grid_steps():
    # the lock is located inside its step: a release 1 us slower locks about that much later,
    # not a whole 1 ms step later or not at all
    params = load_parameters()
    locks = []
    for ramp in (1.5, 1.5 + 1e-6):
        p = params.with_overrides({"launch.clutch_time_s": ramp})
        run = ScenarioRun(p, named(p, "launch"), chunk_s=1.0)
        list(run.chunks())
        locks.append(run.clutch.log.locks[0])
    assert 0.0 < locks[1] - locks[0] < 1e-5
