"""The engine (model/engine.py) in neutral against closed forms: a run-down under its drag, the
governor's steady state against the drag, the start, the stall and a restart, the full-load clamp."""

from __future__ import annotations

import numpy as np
import pytest

from clutch_damper_ros.inputs.scenarios import Scenario, named
from clutch_damper_ros.model.parameters import ParameterError
from clutch_damper_ros.model.simulation import Result
from clutch_damper_ros.runs.runner import ScenarioRun
from clutch_damper_ros.units import rad_per_s_to_rpm, rpm_to_rad_per_s


def _run(params, scenario, before=None) -> tuple[Result, ScenarioRun]:
    run = ScenarioRun(params, scenario, 1e-3, chunk_s=1.0)
    if before is not None:
        before(run)
    return Result.concatenate(list(run.chunks())), run


def _neutral(duration_s: float, rpm: float, **kwargs) -> Scenario:
    return Scenario(name="neutral", duration_s=duration_s, initial_gear=0, combustion=True,
                    initial_engine_speed_rad_per_s=rpm_to_rad_per_s(rpm), **kwargs)


def _spinning_inertia(params) -> float:
    """Engine, damper (both sides and the coils at their radius), input shaft: all of it turns
    together in neutral."""
    v = params.values
    coils = v["arc_spring.count"] * v["arc_spring.mass_kg"] * v["arc_spring.radius_m"] ** 2
    return (v["driveline.engine.inertia_kg_m2"] + v["driveline.flywheel.inertia_kg_m2"] + v["driveline.disc.inertia_kg_m2"]) + v["driveline.hub.inertia_kg_m2"] + v["driveline.gearbox.inertia_kg_m2"] + coils


def test_switched_off_it_runs_down_under_its_drag_as_the_closed_form(params):
    """I w' = -(c0 + c1 w): w(t) = (w0 + c0 / c1) exp(-c1 t / I) - c0 / c1, above the ramp at standstill."""
    def off(run):
        run.engine.state = "off"

    result, _ = _run(params, _neutral(1.5, 3000.0), off)
    inertia, c0, c1 = _spinning_inertia(params), params["engine.drag_nm"], params["engine.drag_nms_per_rad"]
    w0 = rpm_to_rad_per_s(3000.0)
    t = result.time_s
    exact = (w0 + c0 / c1) * np.exp(-c1 * t / inertia) - c0 / c1
    assert exact[-1] > 50.0  # still well above the ramp
    # the drag is held over each 1 ms tick from its start: first order, a few 1e-4 over the run
    assert np.abs(result.speeds_rad_per_s[:, 0] / exact - 1.0).max() < 2e-3


def test_the_idle_governor_holds_idle_and_its_torque_balances_the_drag(params):
    result, run = _run(params.with_overrides({"engine.pulsation": False}), _neutral(3.0, 1000.0))
    rpm = rad_per_s_to_rpm(result.speeds_rad_per_s[:, 0])
    assert abs(rpm[-1] - 800.0) < 0.5 and rpm[-200:].std() < 0.05  # settled at the target
    engine = run.engine
    idle = rpm_to_rad_per_s(800.0)
    held = engine.ki * engine.integral + engine.kp * (idle - result.speeds_rad_per_s[-1, 0])
    assert held == pytest.approx(engine.drag(idle), rel=2e-3)  # steady: combustion = drag at idle
    assert engine.log.stalls == [] and engine.log.clamped_ticks == 0


def test_the_engine_starts_from_rest_and_settles_at_idle(params):
    result, run = _run(params, named(params, "engine_start"))
    rpm = rad_per_s_to_rpm(result.speeds_rad_per_s[:, 0])
    t = result.time_s
    key = params["engine_start.key_on_s"]
    assert rpm[t < key].max() == 0.0  # at rest until the key turns
    (fired,) = run.engine.log.starts
    assert key < fired < key + 0.5  # the starter reaches the firing speed
    assert abs(rpm[-1] - 800.0) < 2.0 and run.engine.state == "running" and not run.engine.starter_on
    assert rpm.max() < 1000.0 and rpm.min() >= 0.0


def test_without_its_governor_it_stalls_is_reported_and_starts_again(params):
    """Tick by tick, as the node runs it: the stall, the engine at rest, a new key turn."""
    from clutch_damper_ros.runs.live import LiveRun, TickInputs

    calm = params.with_overrides({"engine.governor_kp_nms_per_rad": 0.0, "engine.governor_ki_nm_per_rad": 0.0})
    live = LiveRun(calm, _neutral(10.0, 800.0))
    speeds = []
    for _ in range(3000):
        assert live.tick(TickInputs(0.0, 0.0, None)) is None
        speeds.append(live.body_states()[1][0])
    (stalled_at,) = live.engine.log.stalls
    assert live.engine.state == "stalled" and 0.5 < stalled_at < 2.5
    assert rad_per_s_to_rpm(speeds[int(round(stalled_at / 1e-3))]) < calm["engine.stall_speed_rpm"]
    # at rest, and it stays there: no more than the damper's own ringing about zero
    assert min(speeds) > -1e-3 and abs(speeds[-1]) < 1.0
    engine = live.engine  # the governor back, and the key again
    engine.kp, engine.ki = params["engine.governor_kp_nms_per_rad"], params["engine.governor_ki_nm_per_rad"]
    engine.request_start()
    for _ in range(2000):
        assert live.tick(TickInputs(0.0, 0.0, None)) is None
    assert engine.state == "running" and len(engine.log.starts) == 1 and not engine.starter_on
    assert abs(rad_per_s_to_rpm(live.body_states()[1][0]) - 800.0) < 20.0


def test_a_demand_above_full_load_is_clamped_and_counted(params):
    result, run = _run(params, _neutral(0.05, 2000.0, steps=()), lambda r: setattr(r, "_commanded", 1000.0))
    assert run.engine.log.clamped_ticks == 50
    w = result.speeds_rad_per_s[:, 0]
    inertia = _spinning_inertia(params)
    rate = (w[-1] - w[0]) / 0.05
    limit = max(params["engine.full_load_torque_nm"])
    assert rate * inertia < limit  # the engine never gave more than full load
    assert rate * inertia > 0.5 * run.engine.full_load(w[0])


@pytest.mark.parametrize("change, key", [
    ({"engine.full_load_torque_nm": [100.0, 200.0]}, "engine.full_load_speed_rpm"),
    ({"engine.stall_speed_rpm": 900.0}, "engine.stall_speed_rpm"),
    ({"engine.firing_speed_rpm": 400.0}, "engine.firing_speed_rpm"),
    ({"engine.full_load_speed_rpm": [0.0, 3000.0, 2000.0, 4500.0, 6000.0, 6500.0]}, "engine.full_load_speed_rpm"),
    ({"engine.model": "diesel"}, "engine.model"),
])
def test_bad_engine_parameters_are_refused_naming_the_key(params, change, key):
    with pytest.raises(ParameterError, match=key.replace(".", r"\.")):
        params.with_overrides(change)


def test_idle_holds_its_mean_speed_under_the_firing_pulses(params):
    result, run = _run(params, named(params, "idle"))
    rpm = rad_per_s_to_rpm(result.speeds_rad_per_s[:, 0])
    last = result.time_s >= result.time_s[-1] - 0.6  # 16 firing periods at 800 rpm, 2nd order
    assert abs(rpm[last].mean() - 800.0) < 2.0  # the governor on the mean, the pulses around it
    assert 5.0 < np.ptp(rpm[last]) < 100.0 and np.ptp(result.damper_torque_pump_side_nm[last]) > 5.0
    assert run.engine.log.stalls == []
