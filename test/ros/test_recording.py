"""The node's bags: what was published is what was recorded; crashes, full disks, replay."""

from __future__ import annotations

import math
import signal
import subprocess
import sys

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Int32
from std_srvs.srv import SetBool

from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.recording.bag import bag_files, read_bag, read_run_metadata, repair_bag
from clutch_damper_ros.recording.offline import record_scenario
from clutch_damper_ros.recording.replay import resimulate
from test.ros.conftest import QOS, _t, bag_in, read_topic, spin_until



def _agree_where_both_have_it(recorded, received) -> int:
    """Recorded and received torques at the same stamps are equal; returns how many stamps both have."""
    seen = {_t(m): m.wrench.torque.z for m in received}
    common = [(seen[_t(m)], m.wrench.torque.z) for _, m in recorded if _t(m) in seen]
    assert all(a == b for a, b in common)
    return len(common)


def test_a_live_run_is_recorded_as_published_and_resimulates_identically(probe, start_node, tmp_path):
    node = start_node("real_time_factor:=1.0", "record.enabled:=true", f"record.path:={tmp_path}",
                      "start_paused:=true")
    probe.connect()
    probe.call(probe.pause, SetBool.Request(data=False))
    spin_until(probe.node, lambda: False, 0.3)
    probe.engine.publish(Float64(data=80.0))
    spin_until(probe.node, lambda: False, 0.4)
    probe.engine.publish(Float64(data=math.nan))  # refused, recorded as received and as rejected
    probe.gear.publish(Int32(data=9))  # unknown
    probe.gear.publish(Int32(data=4))  # a real shift
    spin_until(probe.node, lambda: False, 0.8)
    probe.call(probe.reset, __import__("std_srvs.srv", fromlist=["Trigger"]).Trigger.Request())
    probe.engine.publish(Float64(data=40.0))
    spin_until(probe.node, lambda: False, 0.5)
    probe.call(probe.pause, SetBool.Request(data=True))
    spin_until(probe.node, lambda: False, 0.3)
    code = node.stop(signal.SIGTERM)
    out = node.output()
    assert code == 0, out[-4000:]
    assert "bag written" in out and "Traceback" not in out

    folder = bag_in(tmp_path)
    recorded = read_topic(folder, "/damper/torque")
    # every message the probe got is in the bag, equal, in order; the probe may get fewer (a
    # Python subscriber of four 1 kHz topics falls behind the node's queue on a loaded machine:
    # 867 of 2157 once, in a full run), the bag has every tick (re-simulation below)
    _assert_received_in_bag(recorded, probe.torque, lambda m: m.wrench.torque.z)
    assert len(recorded) > 1500
    bag_times = [t for t, _ in recorded]
    assert bag_times == sorted(bag_times) and len(set(bag_times)) == len(bag_times)
    _assert_received_in_bag(read_topic(folder, "/damper/elements"), probe.elements, lambda m: list(m.position))
    _assert_received_in_bag(read_topic(folder, "/powertrain/joint_states"), probe.powertrain, lambda m: list(m.velocity))

    commands = [m.data for _, m in read_topic(folder, "/engine_torque_cmd")]
    assert commands[:2] == [80.0, 40.0] or (commands[0] == 80.0 and math.isnan(commands[1]))
    assert len(commands) == 3 and sum(math.isnan(c) for c in commands) == 1
    assert [m.data for _, m in read_topic(folder, "/gear_cmd")] == [9, 4]
    rejected = [(m.name, m.message) for _, m in read_topic(folder, "/clutch_damper/rejected_commands")]
    assert [name for name, _ in rejected] == ["engine_torque_cmd", "gear_cmd"]
    assert "non-finite" in rejected[0][1] and "unknown gear" in rejected[1][1]
    assert [m.data for _, m in read_topic(folder, "/clutch_damper/events")] == ["reset"]
    assert len(read_topic(folder, "/diagnostics")) >= 2
    run = read_run_metadata(folder)
    assert run["source"] == "damper_node" and "record:" in run["parameters"]

    again = resimulate(folder)
    assert again.identical, again.report()
    assert again.ticks == len(recorded)


def _assert_received_in_bag(recorded, received, value) -> None:
    """The received messages are a subsequence of the recorded ones: each equal to the bag's
    message of its stamp, in the bag's order, and at least a tenth of them arrived."""
    assert len(received) >= len(recorded) / 10
    position = {}
    for i, (_, m) in enumerate(recorded):
        position.setdefault(_t(m), []).append(i)  # a reset starts the stamps again
    at = -1
    for m in received:
        later = [i for i in position.get(_t(m), []) if i > at]
        assert later, f"a received message (stamp {_t(m)}) is not in the bag after row {at}"
        at = later[0]
        assert value(recorded[at][1]) == value(m)


def test_a_recording_killed_with_sigkill_keeps_all_but_its_last_second(probe, start_node, tmp_path):
    node = start_node("real_time_factor:=1.0", "record.enabled:=true", f"record.path:={tmp_path}")
    probe.connect()
    spin_until(probe.node, lambda: len(probe.torque) >= 3500, 20.0)
    node.proc.kill()
    node.proc.wait(timeout=10)
    last_published = _t(probe.torque[-1])
    folder = bag_in(tmp_path)
    report = repair_bag(folder)
    assert "repaired" in report[0]
    recorded = read_topic(folder, "/damper/torque")
    stamps = [_t(m) for _, m in recorded]
    assert stamps == [pytest.approx(1e-3 * (i + 1), abs=1e-9) for i in range(len(stamps))]  # from the start, no gap
    assert stamps[-1] >= last_published - 1.3  # 1 s flush interval, plus the drain period
    assert _agree_where_both_have_it(recorded, probe.torque) > 1000
    assert sum(1 for _ in read_bag(folder)) > 4 * len(recorded)


def test_a_recording_as_fast_as_possible_killed_with_sigkill_loses_at_most_a_second_of_bag_time(ros, start_node,
                                                                                               tmp_path):
    """At real_time_factor 0 the bag fills several bag seconds per wall second: a chunk ends by
    bag time (record.flush_interval_s) as well, not by the wall clock alone."""
    from rosgraph_msgs.msg import Clock

    node = start_node("real_time_factor:=0.0", "record.enabled:=true", f"record.path:={tmp_path}")
    watcher = ros.create_node("clock_watcher")
    clock: list[float] = []
    watcher.create_subscription(Clock, "/clock", lambda m: clock.append(m.clock.sec + m.clock.nanosec * 1e-9), 10)
    assert spin_until(watcher, lambda: clock and clock[-1] >= 4.0, 60.0)
    # the watcher leaves while the node still publishes: destroyed after the SIGKILL, its
    # subscription raced Fast DDS's thread that reports the dead participant, and rclpy's
    # destroy_node segfaulted once under load (ros2/rclpy#663, #260); the kill a millisecond
    # later adds a few hundredths of bag time to what the bound below allows
    last_seen = clock[-1]
    watcher.destroy_node()
    node.proc.kill()
    node.proc.wait(timeout=10)
    folder = bag_in(tmp_path)
    repair_bag(folder)
    stamps = [_t(m) for _, m in read_topic(folder, "/damper/torque")]
    assert stamps == [pytest.approx(1e-3 * (i + 1), abs=1e-9) for i in range(len(stamps))]
    # 1 s of bag time in the chunk in progress, and what the writer had not drained (20 ms of wall time)
    assert stamps[-1] >= last_seen - 1.3, (stamps[-1], last_seen)


def test_a_full_disk_stops_the_recording_with_an_error_and_the_simulation_goes_on(probe, start_node, small_disk):
    # 3 MiB: the disk fills seconds after the probe is connected (it must see some of
    # what the bag keeps); 1 MiB less the bag's reserve filled before a slow start connected it
    mount = small_disk("3m")
    node = start_node("real_time_factor:=1.0", "record.enabled:=true", f"record.path:={mount}",
                      "record.flush_interval_s:=0.25")
    probe.connect()
    assert spin_until(probe.node, lambda: probe.diagnostics and "recording stopped" in
                      probe.diagnostics[-1].status[0].message, 60.0)
    status = probe.diagnostics[-1].status[0]
    assert status.level == b"\x02" and "disk full" in probe.diagnostic_values()["recording"]
    before = len(probe.torque)
    assert spin_until(probe.node, lambda: len(probe.torque) > before + 500, 5.0)  # still simulating
    assert node.proc.poll() is None
    assert node.stop(signal.SIGINT) == 0
    assert "recording stopped: disk full" in node.output()
    (mount / "filler").unlink()
    folder = bag_in(mount)
    repair_bag(folder)
    recorded = read_topic(folder, "/damper/torque")
    assert len(recorded) > 500
    stamps = [_t(m) for _, m in recorded]
    assert stamps == [pytest.approx(1e-3 * (i + 1), abs=1e-9) for i in range(len(stamps))]
    assert _agree_where_both_have_it(recorded, probe.torque) > 100


def test_replay_publishes_the_recorded_messages_with_their_timing(ros, tmp_path):
    params = load_parameters().with_overrides({"scenario": "paper_step"})
    folder = tmp_path / "bag"
    record_scenario(params, folder)
    node = ros.create_node("replay_probe")
    arrivals: list[tuple[float, float]] = []  # when the replay wrote each message (its source stamp), its value
    node.create_subscription(WrenchStamped, "damper/torque",
                             lambda m, info: arrivals.append((info["source_timestamp"] * 1e-9, m.wrench.torque.z)), QOS)
    node.create_subscription(JointState, "powertrain/joint_states", lambda m: None, QOS)
    replay = subprocess.Popen([sys.executable, "-m", "clutch_damper_ros.cli", "replay", str(folder), "--publish",
                               "--topics", "/damper/torque", "/powertrain/joint_states", "--wait-for-subscribers", "30"],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    spin_until(node, lambda: replay.poll() is not None and len(arrivals) >= 600, 30.0)
    spin_until(node, lambda: False, 0.2)
    out = replay.stdout.read()
    assert replay.wait(timeout=10) == 0, out
    node.destroy_node()
    assert "published 1200 messages" in out
    recorded = [m.wrench.torque.z for _, m in read_topic(folder, "/damper/torque")]
    assert [v for _, v in arrivals] == recorded
    t = np.array([a for a, _ in arrivals])
    # 600 messages 1 ms apart, played in real time: none written ahead of its schedule (a replay
    # too fast), and the whole not far behind it (too slow).  The writer's own stamps: this
    # subscriber's lag (0.637 s once, then 1.26 s, on a loaded machine) is not the replay's
    ahead = (t - t[0]) - 1e-3 * np.arange(t.size)
    assert ahead.min() > -0.03  # so the replay is paced, not dumped
    assert 0.599 - 0.03 < t[-1] - t[0] < 0.599 + 0.3
    # not the median gap: a replay starved of the CPU catches up on its schedule in bursts, as
    # ros2 bag play does (0.09 ms once, under load); "never ahead" is what tells a paced replay
    assert bag_files(folder)


def test_replay_at_twice_the_rate_with_a_generated_clock(ros, tmp_path):
    from rosgraph_msgs.msg import Clock

    params = load_parameters().with_overrides({"scenario": "paper_step"})
    folder = tmp_path / "bag"
    record_scenario(params, folder)
    node = ros.create_node("replay_clock_probe")
    arrivals: list[float] = []  # when the replay wrote each message (its source stamp)
    clocks: list[int] = []
    node.create_subscription(WrenchStamped, "damper/torque",
                             lambda m, info: arrivals.append(info["source_timestamp"] * 1e-9), QOS)
    node.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec), QOS)
    replay = subprocess.Popen([sys.executable, "-m", "clutch_damper_ros.cli", "replay", str(folder), "--publish",
                               "--topics", "/damper/torque", "--rate", "2", "--clock", "200",
                               "--wait-for-subscribers", "30"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True)
    spin_until(node, lambda: replay.poll() is not None and len(arrivals) >= 600, 30.0)
    spin_until(node, lambda: False, 0.2)
    out = replay.stdout.read()
    assert replay.wait(timeout=10) == 0, out
    node.destroy_node()
    assert len(arrivals) == 600
    # 0.6 s of bag time at rate 2: none written ahead of its schedule, the whole not far behind it
    t = np.array(arrivals)
    assert ((t - t[0]) - 0.5e-3 * np.arange(t.size)).min() > -0.03
    assert 0.2995 - 0.03 < t[-1] - t[0] < 0.2995 + 0.3
    assert len(clocks) >= 40 and clocks == sorted(clocks)  # 200 Hz over 0.3 s, bag time moving forward
    assert clocks[-1] - clocks[0] == pytest.approx(0.6e9, abs=0.08e9)  # bag time, twice as fast as the wall


def test_an_unwritable_record_path_is_reported_and_the_node_runs_on(probe, start_node, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    node = start_node("real_time_factor:=1.0", "record.enabled:=true", f"record.path:={blocker}")
    probe.connect()
    assert spin_until(probe.node, lambda: probe.diagnostics and len(probe.torque) > 500, 15.0)
    status = probe.diagnostics[-1].status[0]
    assert status.level == b"\x02" and "cannot create the bag folder" in probe.diagnostic_values()["recording"]
    assert node.stop(signal.SIGINT) == 0
    assert "recording not started" in node.output()


def test_replay_loops_until_interrupted(ros, tmp_path):
    params = load_parameters().with_overrides({"scenario": "paper_step", "paper_step.duration_s": 0.2})
    folder = tmp_path / "bag"
    record_scenario(params, folder)
    node = ros.create_node("replay_loop_probe")
    values: list[float] = []
    node.create_subscription(WrenchStamped, "damper/torque", lambda m: values.append(m.wrench.torque.z), QOS)
    replay = subprocess.Popen([sys.executable, "-m", "clutch_damper_ros.cli", "replay", str(folder), "--publish",
                               "--topics", "/damper/torque", "--loop", "--wait-for-subscribers", "30"],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert spin_until(node, lambda: len(values) >= 450, 30.0)  # a third pass has begun
    replay.send_signal(signal.SIGINT)
    assert replay.wait(timeout=10) == 0
    node.destroy_node()
    assert values[:200] == values[200:400]  # each pass plays the same recording


def test_the_node_rotates_its_bag_by_duration_as_rosbag2_does(probe, start_node, tmp_path):
    node = start_node("real_time_factor:=1.0", "record.enabled:=true", f"record.path:={tmp_path}",
                      "record.max_bag_duration_s:=1.0")
    probe.connect()
    assert spin_until(probe.node, lambda: len(probe.torque) > 2500, 20.0)
    assert node.stop(signal.SIGINT) == 0
    folder = bag_in(tmp_path)
    files = sorted(folder.glob("*.mcap"))
    assert len(files) >= 3
    recorded = read_topic(folder, "/damper/torque")  # rosbags reads across the files
    stamps = [_t(m) for _, m in recorded]
    assert stamps == [pytest.approx(1e-3 * (i + 1), abs=1e-9) for i in range(len(stamps))]
    assert _agree_where_both_have_it(recorded, probe.torque) > 2000
