"""The damper node over real DDS, against the model core run offline."""

from __future__ import annotations

import math
import re
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from std_msgs.msg import Float64, Int32
from std_srvs.srv import SetBool, Trigger

from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.inputs import paper_step
from clutch_damper_ros.runs import run_scenario
from test.ros.conftest import _t, bag_in, read_topic, spin_until

def test_paper_scenario_over_dds_matches_the_offline_model(probe, start_node, tmp_path):
    node = start_node("scenario:=paper_step", "real_time_factor:=1.0", "start_paused:=true",
                      "record.enabled:=true", f"record.path:={tmp_path}")
    probe.connect()
    probe.call(probe.pause, SetBool.Request(data=False))
    spin_until(probe.node, lambda: node.proc.poll() is not None and len(probe.torque) >= 600, 20.0)
    spin_until(probe.node, lambda: False, 0.3)
    assert node.proc.wait(timeout=10) == 0
    assert "scenario 'paper_step' done" in node.output()
    # every tick published once: the node's bag (this test's subscriber may miss some under load)
    folder = bag_in(tmp_path)
    for topic in ("/damper/torque", "/damper/elements", "/powertrain/joint_states"):
        stamps = np.array([_t(m) for _, m in read_topic(folder, topic)])
        assert np.allclose(stamps, np.arange(1, 601) * 1e-3, atol=1e-9), topic  # stamped with simulation time

    params = load_parameters()
    offline = run_scenario(params, paper_step(params), record_interval_s=1e-3)

    def rows(messages):
        return np.rint(np.array([_t(m) for m in messages]) / 1e-3).astype(int)

    # what arrived over DDS, each message against the offline run at its own stamp
    assert min(len(probe.torque), len(probe.turbine), len(probe.elements), len(probe.powertrain)) >= 100
    torque = np.array([m.wrench.torque.z for m in probe.torque])
    assert np.abs(torque - offline.damper_torque_pump_side_nm[rows(probe.torque)]).max() < 1e-9
    turbine = np.array([m.wrench.torque.z for m in probe.turbine])
    assert np.abs(turbine - offline.damper_torque_turbine_side_nm[rows(probe.turbine)]).max() < 1e-9
    assert max(m.wrench.torque.z for _, m in read_topic(folder, "/damper/torque")) == pytest.approx(145.0, abs=3.0)

    elements = probe.elements[len(probe.elements) // 2]
    row = rows([elements])[0]
    assert list(elements.name) == [f"element_{i:02d}" for i in range(1, 11)]
    assert np.allclose(elements.position, offline.element_displacement_m[row], atol=1e-12)
    assert np.allclose(elements.effort, offline.element_normal_force_n[row], rtol=1e-9)
    first = probe.powertrain[0]
    assert list(first.name) == ["engine", "turbine", "gearbox", "wheel_left", "wheel_right", "vehicle", "clutch"]
    assert np.allclose(first.velocity[:6], offline.speeds_rad_per_s[rows([first])[0]], rtol=1e-12)
    wheel = 40 / 3.6 / params["vehicle.tyre_radius_m"]
    assert offline.speeds_rad_per_s[1, 3] == pytest.approx(wheel, rel=1e-6)  # 40 km/h in 3rd
    assert offline.speeds_rad_per_s[1, 0] == pytest.approx(wheel * params.overall_ratio(3), rel=1e-6)
    assert np.allclose([m.velocity[5] for m in probe.powertrain], offline.speeds_rad_per_s[rows(probe.powertrain), 5],
                       rtol=1e-12)


def test_bad_inputs_are_refused_counted_and_outputs_stay_finite(probe, start_node):
    node = start_node("real_time_factor:=1.0", "max_command_rate_hz:=100.0")
    probe.connect()
    for value in (60.0, math.nan, math.inf, -math.inf, 1e12):
        probe.engine.publish(Float64(data=value))
    probe.resistance.publish(Float64(data=math.nan))
    probe.gear.publish(Int32(data=9))
    probe.gear.publish(Int32(data=4))
    for value in (math.nan, -0.1, 1.5, 0.0):  # the last one opens the clutch: the engine runs away from the disc
        probe.clutch.publish(Float64(data=value))
    for value in (math.nan, 2.0):
        probe.pedal.publish(Float64(data=value))
    spin_until(probe.node, lambda: False, 0.5)  # delivered before the flood overwrites the history
    end = time.monotonic() + 1.5
    while time.monotonic() < end:  # a flood, as fast as Python publishes (several kHz)
        probe.engine.publish(Float64(data=50.0))
    last = [0.0]

    def steady_then_flood_counted() -> bool:
        # after the flood, a client going on at 20 Hz: a command left alone goes stale after
        # command_timeout_s and ramps to 0, which is not what this test is about
        if time.monotonic() - last[0] > 0.05:
            probe.engine.publish(Float64(data=50.0))
            last[0] = time.monotonic()
        return len(probe.diagnostics) >= 2 and any(
            k.startswith("rejected engine_torque_cmd: flood") for k in probe.diagnostic_values())

    assert spin_until(probe.node, steady_then_flood_counted, 15.0)
    spin_until(probe.node, lambda: steady_then_flood_counted() and False, 0.3)  # ticks published after the last command
    values = probe.diagnostic_values()
    assert int(values["rejected engine_torque_cmd: non-finite"]) == 3
    assert int(values["rejected engine_torque_cmd: beyond limit, clamped"]) == 1
    assert int(values["rejected resistance_torque_cmd: non-finite"]) == 1
    assert int(values["rejected gear_cmd: unknown gear"]) == 1
    assert int(values["rejected clutch_cmd: non-finite"]) == 1
    assert int(values["rejected clutch_cmd: outside [0, 1]"]) == 2
    assert int(values["rejected pedal_cmd: non-finite"]) == 1 and int(values["rejected pedal_cmd: outside [0, 1]"]) == 1
    assert values["clutch"] == "slipping" and values["clutch engagement"] == "0.000"
    assert probe.powertrain[-1].name[-1] == "clutch" and probe.powertrain[-1].velocity[-1] > 10.0
    assert node.proc.poll() is None  # still running
    outputs = [m.wrench.torque.z for m in probe.torque] + [x for m in probe.elements for x in (*m.position, *m.velocity, *m.effort)]
    outputs += [x for m in probe.powertrain for x in (*m.position, *m.velocity, *m.effort)]
    assert outputs and all(math.isfinite(x) for x in outputs)
    assert probe.powertrain[-1].effort[0] == pytest.approx(50.0)  # the last valid torque is applied
    assert node.stop(signal.SIGINT) == 0


def test_pause_stops_time_and_reset_returns_to_the_initial_state(probe, start_node):
    node = start_node("real_time_factor:=1.0")
    probe.connect()
    probe.engine.publish(Float64(data=80.0))
    spin_until(probe.node, lambda: False, 0.5)
    answer = probe.call(probe.pause, SetBool.Request(data=True))
    paused_at = float(re.search(r"paused at t = ([0-9.]+) s", answer.message).group(1))
    assert paused_at > 0.4
    spin_until(probe.node, lambda: False, 0.8)
    # nothing newer than the tick under way when the pause came: by the simulated time of what
    # arrives, against the node's own word, not by what had arrived 0.3 s after the pause (a
    # subscriber on a loaded machine was 0.15 s of ticks behind then: that failed it, under load)
    assert max(_t(m) for m in probe.torque) <= paused_at + 1e-3 + 1e-9
    count = len(probe.torque)
    probe.call(probe.pause, SetBool.Request(data=False))
    assert spin_until(probe.node, lambda: len(probe.torque) > count + 50, 5.0)
    before = _t(probe.torque[-1])
    assert probe.call(probe.reset, Trigger.Request()).success
    assert spin_until(probe.node, lambda: _t(probe.torque[-1]) < before and _t(probe.powertrain[-1]) < before, 5.0)
    after = probe.powertrain[-1]
    # back near t = 0 in the configured initial state: engine angle = initial speed x time
    assert _t(after) < 0.5
    assert after.position[0] == pytest.approx(probe.powertrain[0].velocity[0] * _t(after), abs=0.5)
    assert node.stop(signal.SIGTERM) == 0


def test_refused_parameter_file_exits_non_zero_naming_the_key(tmp_path):
    import subprocess
    import sys

    bad = tmp_path / "bad.yaml"
    bad.write_text("clutch_damper:\n  ros__parameters:\n    arc_spring.mass_kg: -1.0\n")
    done = subprocess.run([sys.executable, "-m", "clutch_damper_ros.ros.node", "--ros-args", "--params-file", str(bad)],
                          capture_output=True, text=True, timeout=30)
    assert done.returncode == 2
    assert "arc_spring.mass_kg" in done.stdout + done.stderr


def test_a_live_torque_step_matches_the_offline_model_fed_the_applied_inputs(probe, start_node, tmp_path):
    from clutch_damper_ros.runs.live import steps_per_tick
    from clutch_damper_ros.model.simulation import Simulation

    node = start_node("real_time_factor:=1.0", "start_paused:=true", "command_timeout_s:=30.0",
                      "record.enabled:=true", f"record.path:={tmp_path}")
    probe.connect()
    probe.call(probe.pause, SetBool.Request(data=False))
    spin_until(probe.node, lambda: len(probe.powertrain) >= 200, 5.0)
    probe.engine.publish(Float64(data=80.0))  # a step at whatever simulated time it lands
    spin_until(probe.node, lambda: len(probe.powertrain) >= 700, 5.0)
    assert node.stop() == 0
    spin_until(probe.node, lambda: False, 0.2)
    # what the node published, from its bag: this test's subscriber missed runs of every other
    # tick when the machine was loaded (740 of 838 once), reliable QoS or not
    folder = bag_in(tmp_path)
    published = [m for _, m in read_topic(folder, "/powertrain/joint_states")]
    torques = {_t(m): m.wrench.torque.z for _, m in read_topic(folder, "/damper/torque")}
    times = np.array([_t(m) for m in published])
    n = times.size
    assert n >= 700 and np.allclose(times, np.arange(1, n + 1) * 1e-3, atol=1e-9)  # every tick, none skipped
    applied = [m.effort[0] for m in published]
    assert applied[0] == 0.0 and applied[-1] == 80.0
    received = {_t(m): m.wrench.torque.z for m in probe.torque}
    assert len(received) >= 200 and all(torques[t] == v for t, v in received.items())  # over DDS: the same bits

    params = load_parameters()
    sim = Simulation(params)
    sim.set_rolling(params["paper_step.initial_vehicle_speed_m_per_s"], params["paper_step.gear"])
    buf = sim.record_buffers(1)
    offline = []
    for torque in applied:
        sim.engine_torque_nm = torque
        buf.rows = 0
        sim.advance(steps_per_tick(params), buf, 0, True)  # the end state only
        offline.append(buf.torque[0, 0])
    live = np.array([torques[t] for t in times])
    assert np.abs(live - np.array(offline)).max() < 1e-9
    assert live.max() > 80.0  # the step went through the damper, with its overshoot


def test_a_gear_change_shifts_without_a_jump(probe, start_node, tmp_path):
    node = start_node("real_time_factor:=1.0", "record.enabled:=true", f"record.path:={tmp_path}")
    probe.connect()
    # a driver holds the pedal: commands keep coming, well within command_timeout_s
    probe.node.create_timer(0.05, lambda: probe.engine.publish(Float64(data=60.0)))
    assert spin_until(probe.node, lambda: probe.powertrain and probe.powertrain[-1].effort[0] == 60.0, 5.0)
    spin_until(probe.node, lambda: False, 1.0)  # the step's transient dies down
    shift_requested = _t(probe.powertrain[-1])
    probe.gear.publish(Int32(data=4))
    assert spin_until(probe.node, lambda: len(probe.diagnostics) > 0 and probe.diagnostic_values()["gear"] == "4"
                      and _t(probe.powertrain[-1]) > shift_requested + 1.5, 8.0)
    spin_until(probe.node, lambda: False, 0.3)
    # the last tick seen while the probe still spun, and so still sent the pedal: after it the
    # node runs on until SIGINT stops it, and under load its command went stale there (0.62 s
    # old at the bag's end once: 46 of the 60 N*m, command_timeout_s ramping it down)
    last_seen = _t(probe.powertrain[-1])
    assert node.stop() == 0
    # what the node published, every tick of it (its bag): a subscriber here misses ticks on a
    # loaded machine (60 % of them received 1 ms apart once, under load; issue 21)
    published = [m for _, m in read_topic(bag_in(tmp_path), "/powertrain/joint_states")]
    shift = [m for m in published if _t(m) >= shift_requested]
    drive = np.array([m.effort[3] for m in shift])  # left drive shaft torque
    ticks = np.diff([_t(m) for m in shift]) / 1e-3
    assert np.all(np.round(ticks) == 1)  # every tick, 1 ms apart
    assert abs(drive[0]) > 50.0 and np.abs(drive).min() < 1e-6  # loaded, then unloaded while shifting
    # no step out of gear, in neutral, back in
    assert np.abs(np.diff(drive)).max() < 0.05 * abs(drive[0])
    engine = [m.effort[0] for m in shift if _t(m) <= last_seen]
    assert min(engine) == 0.0 and engine[-1] == 60.0  # torque cut during the shift, back afterwards
    last = published[-1]
    assert last.velocity[2] == pytest.approx(load_parameters().overall_ratio(4) * last.velocity[3], rel=5e-3)
    received = {_t(m): m.effort[3] for m in probe.powertrain}  # and over DDS the same, where it arrived
    assert all(received[_t(m)] == m.effort[3] for m in shift if _t(m) in received)


def test_parameter_changes_are_validated_then_applied_or_refused(probe, start_node):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    node = start_node("real_time_factor:=1.0")
    probe.connect()
    client = probe.node.create_client(SetParameters, "clutch_damper/set_parameters")
    assert client.wait_for_service(timeout_sec=10.0)

    def set_double(name, value):
        p = Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))
        return probe.call(client, SetParameters.Request(parameters=[p])).results[0]

    applied = set_double("max_engine_torque_nm", 30.0)
    assert applied.successful
    probe.node.create_timer(0.05, lambda: probe.engine.publish(Float64(data=60.0)))
    assert spin_until(probe.node, lambda: probe.powertrain and probe.powertrain[-1].effort[0] == 30.0, 5.0)
    refused = probe.call(client, SetParameters.Request(parameters=[Parameter(
        name="arc_spring.elements", value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=20))])).results[0]
    assert not refused.successful and "read-only" in refused.reason  # it needs a restart
    bad = set_double("driveline.engine.inertia_kg_m2", -1.0)
    assert not bad.successful and "driveline.engine.inertia_kg_m2" in bad.reason
    assert node.stop() == 0


def test_an_outside_client_sees_each_parameter_described_with_type_unit_range_and_read_only(probe, start_node):
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import DescribeParameters, ListParameters

    from clutch_damper_ros.model.parameters import SCHEMA

    node = start_node("real_time_factor:=0.0", "start_paused:=true")
    probe.connect()
    lister = probe.node.create_client(ListParameters, "clutch_damper/list_parameters")
    describer = probe.node.create_client(DescribeParameters, "clutch_damper/describe_parameters")
    assert lister.wait_for_service(timeout_sec=10.0) and describer.wait_for_service(timeout_sec=10.0)
    names = list(probe.call(lister, ListParameters.Request()).result.names)
    assert set(SCHEMA) <= set(names)
    described = probe.call(describer, DescribeParameters.Request(names=names)).descriptors
    assert [d.name for d in described] == names  # each its own (one shared object once named them all alike)
    by_name = {d.name: d for d in described}
    assert all(by_name[k].description for k in SCHEMA)  # what config/default.yaml says of each
    mu = by_name["friction.static_coefficient"]
    assert mu.type == ParameterType.PARAMETER_DOUBLE and "mu_s" in mu.description and not mu.read_only
    assert mu.floating_point_range[0].from_value == 0.0 and mu.additional_constraints == "must be >= 0"
    elements = by_name["arc_spring.elements"]
    assert elements.type == ParameterType.PARAMETER_INTEGER and elements.read_only
    assert elements.integer_range[0].from_value == 1
    rate = by_name["publish_rate_hz"]
    assert rate.read_only and rate.floating_point_range[0].to_value == 10000.0
    assert by_name["rerun"].type == ParameterType.PARAMETER_STRING and "off" in by_name["rerun"].additional_constraints
    assert by_name["gears.ratios"].type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert node.stop() == 0


def _scenario_to_its_end(probe, start_node, tmp_path, *params: str):
    """The node on a scenario as fast as it can go, recorded, started once the probe is
    connected; the bag's folder and its last /diagnostics values."""
    node = start_node(*params, "real_time_factor:=0.0", "start_paused:=true", "record.enabled:=true",
                      f"record.path:={tmp_path}")
    probe.connect()
    probe.call(probe.pause, SetBool.Request(data=False))
    assert node.proc.wait(timeout=60) == 0
    folder = bag_in(tmp_path)
    return folder, dict((kv.key, kv.value) for kv in read_topic(folder, "/diagnostics")[-1][1].status[0].values)


def test_hysteresis_scenario_drives_the_bench_and_ends(probe, start_node, tmp_path):
    # as fast as it can go: its bag has every tick, a subscriber here only what it kept up with
    folder, _ = _scenario_to_its_end(probe, start_node, tmp_path, "scenario:=hysteresis", "bench.cycles:=1")
    powertrain = [m for _, m in read_topic(folder, "/powertrain/joint_states")]
    params = load_parameters()
    assert len(powertrain) == int(round(1.0 / params["bench.frequency_hz"] / 1e-3))  # one cycle, every tick
    windup = np.array([m.position[0] - m.position[1] for m in powertrain])
    torque = np.array([m.wrench.torque.z for _, m in read_topic(folder, "/damper/torque")])
    amplitude, mean = params["bench.amplitude_rad"], params["bench.mean_windup_rad"]
    assert windup.min() == pytest.approx(mean - amplitude, abs=1e-3) and windup.max() == pytest.approx(mean + amplitude, abs=1e-3)
    assert torque.max() > 100.0 and np.all(np.isfinite(torque))
    speeds = np.array([m.velocity[1] for m in powertrain])
    assert np.ptp(speeds) == 0.0  # the turbine side is held at the bench speed
    spin_until(probe.node, lambda: len(probe.torque) > 0, 2.0)
    assert probe.torque  # and it went out over DDS


def test_the_engine_start_runs_in_the_node_reports_the_engine_and_re_simulates(probe, start_node, tmp_path):
    from clutch_damper_ros.recording.replay import resimulate

    folder, final = _scenario_to_its_end(probe, start_node, tmp_path, "scenario:=engine_start")
    speeds = np.array([m.velocity[0] for _, m in read_topic(folder, "/powertrain/joint_states")])
    params = load_parameters()
    assert speeds.size == 2000 and speeds[:100].max() == 0.0  # at rest until the key turns at 0.1 s
    assert abs(speeds[-1] * 30.0 / np.pi - params["engine.idle_speed_rpm"]) < 2.0
    assert final["engine state"] == "running" and final["engine starts"] == "1" and final["engine stalls"] == "0"
    assert resimulate(folder).identical


def test_a_launch_runs_in_the_node_reports_the_clutch_and_re_simulates(probe, start_node, tmp_path):
    from clutch_damper_ros.recording.replay import resimulate

    folder, final = _scenario_to_its_end(probe, start_node, tmp_path, "scenario:=launch", "launch.duration_s:=1.2")
    joints = [m for _, m in read_topic(folder, "/powertrain/joint_states")]
    assert len(joints) == 1200 and list(joints[0].name)[-1] == "clutch"
    slip = np.array([m.velocity[6] for m in joints])
    assert slip[0] == pytest.approx(800.0 * np.pi / 30.0) and slip[-1] == 0.0  # slipping from idle, then locked
    assert final["clutch"] == "locked" and final["clutch locks"] == "1" and float(final["clutch energy [kJ]"]) > 0.5
    assert final["engine state"] == "running"
    assert resimulate(folder).identical


def _can_take_sched_fifo(priority: int) -> bool:
    """Whether a process of this user may run at SCHED_FIFO ``priority`` (tried in a child)."""
    import subprocess
    import sys

    code = f"import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param({priority}))"
    return subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=30).returncode == 0


def test_the_node_reports_its_own_timing_and_takes_a_realtime_priority(probe, start_node):
    node = start_node("real_time_factor:=1.0", "realtime_priority:=10")
    probe.connect()
    for k in range(10):
        probe.engine.publish(Float64(data=10.0 + k))
        spin_until(probe.node, lambda: False, 0.05)
    assert spin_until(probe.node, lambda: probe.diagnostics and "command latency in node p99 [ms]" in
                      probe.diagnostic_values(), 10.0)
    values = probe.diagnostic_values()
    assert 0.0 < float(values["command latency in node p50 [ms]"]) < 50.0  # one tick + publishing, not seconds
    # the lateness figures are a distribution of real samples: ordered, and not seconds in a 1 ms loop
    late = [float(values[f"tick start lateness {q} [ms]"]) for q in ("p50", "p99", "max")]
    assert late[0] <= late[1] <= late[2] < 1000.0
    # whether the priority could be granted here decides what the node must have done: look at
    # its threads from outside (/proc/<pid>/task/*/stat: rt_priority and policy, fields 40 and 41)
    grantable = _can_take_sched_fifo(10)
    policies = []
    for stat in Path(f"/proc/{node.proc.pid}/task").glob("*/stat"):
        fields = stat.read_text().rsplit(")", 1)[1].split()
        policies.append((int(fields[41 - 3]), int(fields[40 - 3])))  # (policy, rt_priority); fields from 3 on
    assert ((1, 10) in policies) == grantable, policies  # SCHED_FIFO = 1
    assert node.stop(signal.SIGINT) == 0
    out = node.output()
    assert ("SCHED_FIFO priority 10" in out) == grantable and ("not granted" in out) != grantable


def test_a_profile_drives_the_node_through_its_shifts_as_offline(probe, start_node, tmp_path):
    """scenario: profile over DDS: the node runs the file's torque and gear rows (shifts
    included) tick for tick as LiveRun does offline."""
    from clutch_damper_ros.runs.live import LiveRun

    profile = tmp_path / "shift.csv"
    profile.write_text("# initial_vehicle_speed_m_per_s: 11.1111111\n# initial_gear: 3\n# duration_s: 0.8\n"
                       "time_s,engine_torque_nm,gear\n0.0,20.0,3\n0.1,60.0,3\n0.2,60.0,4\n")
    node = start_node("scenario:=profile", f"profile.path:={profile}", "real_time_factor:=0.0", "start_paused:=true")
    probe.connect()
    probe.call(probe.pause, SetBool.Request(data=False))
    spin_until(probe.node, lambda: node.proc.poll() is not None and len(probe.torque) >= 800, 30.0)
    spin_until(probe.node, lambda: False, 0.3)
    assert node.proc.wait(timeout=10) == 0
    assert "scenario 'profile' done" in node.output()
    params = load_parameters().with_overrides({"scenario": "profile", "profile.path": str(profile)})
    live = LiveRun(params)
    offline, ratios = [], []
    while not live.scenario_done:
        assert live.tick(live.scenario_inputs()) is None
        offline.append(live.damper_torque_pump_side_nm)
        ratios.append(live.overall_ratio)
    torque = np.array([m.wrench.torque.z for m in probe.torque])
    assert torque.size == len(offline) == 800
    assert np.array_equal(torque, offline)
    assert {0.0, params.overall_ratio(3), params.overall_ratio(4)} <= set(ratios)  # through neutral into 4th


def test_a_bad_profile_stops_the_node_at_start_naming_file_line_and_column(tmp_path):
    import subprocess
    import sys

    profile = tmp_path / "bad.csv"
    profile.write_text("# initial_vehicle_speed_m_per_s: 11.1\ntime_s,engine_torque_nm,gear\n0.0,20.0,3\n0.1,x,3\n")
    done = subprocess.run([sys.executable, "-m", "clutch_damper_ros.ros.node", "--ros-args", "-p", "scenario:=profile",
                           "-p", f"profile.path:={profile}"], capture_output=True, text=True, timeout=30)
    assert done.returncode == 2
    assert f"{profile}, line 4, column 'engine_torque_nm': 'x' is not a number" in done.stdout + done.stderr


def test_the_firing_harmonics_reach_the_node_and_its_engine_effort(probe, start_node):
    """engine.pulsation on the node: the published engine effort is the command plus the 2nd
    order's 60 N*m, tick for tick as LiveRun computes it offline."""
    from clutch_damper_ros.runs.live import LiveRun

    node = start_node("scenario:=paper_step", "engine.pulsation:=true", "real_time_factor:=0.0", "start_paused:=true")
    probe.connect()
    probe.call(probe.pause, SetBool.Request(data=False))
    spin_until(probe.node, lambda: node.proc.poll() is not None and len(probe.powertrain) >= 600, 30.0)
    spin_until(probe.node, lambda: False, 0.3)
    assert node.proc.wait(timeout=10) == 0
    effort = np.array([m.effort[0] for m in probe.powertrain])
    live = LiveRun(load_parameters().with_overrides({"scenario": "paper_step", "engine.pulsation": True}))
    offline = []
    while not live.scenario_done:
        live.tick(live.scenario_inputs())
        offline.append(live.body_states()[2][0])
    assert np.array_equal(effort, offline)
    after = effort[100:]  # from 0.1 s: 100 N*m and its 2nd order
    assert after.max() == pytest.approx(160.0, abs=1.0) and after.min() == pytest.approx(40.0, abs=1.0)


def test_a_parameter_overlay_is_taken_by_the_node_as_a_second_params_file(probe, start_node, tmp_path):
    """The node takes a partial file (what identify writes) after the full one, as the command
    line's --overlay does: the same run, tick for tick."""
    from clutch_damper_ros.model.parameters import DEFAULT_CONFIG, apply_overlay

    overlay = tmp_path / "fitted.yaml"
    overlay.write_text("clutch_damper:\n  ros__parameters:\n    friction:\n      static_coefficient: 0.09\n"
                       "      kinetic_coefficient: 0.085\n    arc_spring:\n      rate_n_per_m: 25000.0\n")
    node = start_node("scenario:=paper_step", "real_time_factor:=0.0", "start_paused:=true",
                      params_files=(DEFAULT_CONFIG, overlay))
    probe.connect()
    probe.call(probe.pause, SetBool.Request(data=False))
    spin_until(probe.node, lambda: node.proc.poll() is not None and len(probe.torque) >= 600, 30.0)
    spin_until(probe.node, lambda: False, 0.3)
    assert node.proc.wait(timeout=10) == 0
    params = apply_overlay(load_parameters(), overlay)
    assert params["arc_spring.rate_n_per_m"] == 25000.0
    offline = run_scenario(params, paper_step(params), record_interval_s=1e-3)
    torque = np.array([m.wrench.torque.z for m in probe.torque])
    assert np.abs(torque - offline.damper_torque_pump_side_nm[1:601]).max() < 1e-9
    default = run_scenario(load_parameters(), paper_step(load_parameters()), record_interval_s=1e-3)
    assert np.abs(torque - default.damper_torque_pump_side_nm[1:601]).max() > 1.0  # the overlay did change the run


def test_the_error_control_reports_substeps_per_tick_and_warns_when_a_tick_overruns(probe, start_node):
    """Given 1 ns of each 1 ms tick, no tick computes within its budget: the node warns on
    /diagnostics, says how many substeps its ticks took, and keeps running."""
    node = start_node("real_time_factor:=1.0", "tick_budget_fraction:=1.0e-6", "command_timeout_s:=30.0")
    probe.connect()
    probe.engine.publish(Float64(data=100.0))  # a tip-in: the control subdivides
    assert spin_until(probe.node, lambda: probe.diagnostics and int(probe.diagnostic_values().get(
        "ticks over budget since the last report", "0")) > 0, 15.0)
    status = probe.diagnostics[-1].status[0]
    assert status.level == b"\x01" and "needed more than their compute budget" in status.message  # WARN
    values = probe.diagnostic_values()
    worst = int(values["substeps per tick"].split("worst ")[1].split()[0])
    assert worst >= 2  # the two halves of a grid step at the least
    assert 0.0 < float(values["smallest substep [s]"]) <= 5e-4
    assert node.stop() == 0
