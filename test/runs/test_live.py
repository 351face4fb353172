"""model.live: the tick loop the node, offline recording and re-simulation share."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.inputs import paper_step
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.runs.live import LiveRun, TickInputs, steps_per_tick
from clutch_damper_ros.model.parameters import ParameterError


def test_ticks_reproduce_the_offline_run_exactly():
    params = load_parameters().with_overrides({"scenario": "paper_step"})
    live = LiveRun(params)
    torques = []
    while not live.scenario_done:
        assert live.tick(live.scenario_inputs()) is None
        assert live.buffer.t[0] == pytest.approx(live.sim.time_s, abs=1e-12)  # the tick's end state
        torques.append(live.damper_torque_pump_side_nm)
    result = run_scenario(params, paper_step(params))
    assert len(torques) == 600 and live.time_ns == 600_000_000
    every = live.steps_per_tick
    assert np.array_equal(np.array(torques), result.damper_torque_pump_side_nm[every::every])  # bit for bit


def test_a_diverged_state_resets_to_the_initial_state_and_says_why():
    params = load_parameters()
    live = LiveRun(params)
    for _ in range(10):
        live.tick(TickInputs(50.0, 0.0, None))
    initial = LiveRun(params)
    live.sim.v[3] = math.nan  # what a diverging integrator leaves behind
    why = live.tick(TickInputs(50.0, 0.0, None))
    assert why is not None and live.divergences == 1
    assert live.sim.time_s == 0.0 and np.array_equal(live.sim.v, initial.sim.v)
    assert live.tick(TickInputs(50.0, 0.0, None)) is None
    x, v, normal = live.element_states()
    q, w, effort = live.body_states()
    assert all(np.isfinite(a).all() for a in (x, v, normal, q, w, effort))


def test_the_tick_must_be_a_whole_number_of_steps():
    params = load_parameters().with_overrides({"publish_rate_hz": 3000.0})
    with pytest.raises(ParameterError, match="whole number"):
        steps_per_tick(params)


def test_a_bench_with_stroke_harmonics_starts_and_runs_live_as_offline():
    # one set-up for both runs (Simulation.start): the live run once dropped the harmonics
    import dataclasses

    from clutch_damper_ros.inputs.scenarios import bench_hysteresis

    p = load_parameters().with_overrides({"bench.cycles": 1})
    plain = bench_hysteresis(p)
    scenario = dataclasses.replace(plain, bench=dataclasses.replace(plain.bench, harmonics=((0.02, 0.01),)))
    offline = run_scenario(p, scenario, record_interval_s=1e-3)
    live = LiveRun(p, scenario)
    torque = [live.damper_torque_pump_side_nm]
    while not live.scenario_done:
        assert live.tick(live.scenario_inputs()) is None
        torque.append(live.damper_torque_pump_side_nm)
    assert np.array_equal(np.array(torque), offline.damper_torque_pump_side_nm)
    assert not np.array_equal(offline.damper_torque_pump_side_nm,
                              run_scenario(p, plain, record_interval_s=1e-3).damper_torque_pump_side_nm)


def test_new_parameter_values_keep_the_idle_scenarios_firing_pulses_and_the_clutchs_inertias():
    from clutch_damper_ros.model.layout import P_I_PUMP, P_PULSE_COUNT

    params = load_parameters(overrides=["scenario=idle"])
    live = LiveRun(params)
    for _ in range(5):
        live.tick(live.scenario_inputs())
    live.apply_parameters(params.with_overrides({"engine.governor_kp_nms_per_rad": 2.5,
                                                 "driveline.disc.inertia_kg_m2": 0.01}))
    assert live.sim.packed[P_PULSE_COUNT] == 1.0  # the scenario's pulses, whatever engine.pulsation says
    # the disc is a stage of its own: the pump gains it, the engine side keeps its 0.195
    assert live.sim.packed[P_I_PUMP] == pytest.approx(0.205) and live.clutch.engine_side == pytest.approx(0.195)
    assert live.clutch.disc == 0.01
