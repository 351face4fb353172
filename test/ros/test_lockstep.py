"""Lockstep and the closed loop over real DDS: the node, the controller node and a probe, each its own
process or node, on an isolated domain."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import SetBool

from clutch_damper_ros.recording import cdr
from clutch_damper_ros.recording.bag import read_bag
from clutch_damper_ros.ros import closed_loop
from test.ros.conftest import QOS, _t, spin_until


def _quiet(probe, seconds: float) -> int:
    """Spin for ``seconds``; the number of torque messages at the end."""
    spin_until(probe.node, lambda: False, seconds)
    return len(probe.torque)


def test_one_command_releases_one_period_and_waiting_never_advances_time(probe, start_node):
    node = start_node("lockstep:=true", "lockstep_period_ticks:=10", "lockstep_timeout_s:=0.5", "real_time_factor:=0.0")
    clock: list = []
    probe.node.create_subscription(Clock, "/clock", clock.append, QOS)
    probe.connect()
    assert spin_until(probe.node, lambda: len(probe.torque) >= 1 and len(clock) >= 1, 10.0)  # the state at t = 0
    assert _t(probe.torque[0]) == 0.0 and _quiet(probe, 1.0) == 1  # and nothing more without a command
    probe.engine.publish(Float64(data=50.0))
    assert spin_until(probe.node, lambda: len(probe.torque) >= 11, 5.0)
    assert _quiet(probe, 0.7) == 11  # one message, one period of 10 ticks: never more
    assert [round(_t(m) * 1e3) for m in probe.torque] == list(range(11))
    assert [round(c.clock.sec * 1e3 + c.clock.nanosec * 1e-6) for c in clock] == list(range(11))  # /clock every tick
    assert probe.powertrain[-1].effort[0] == 50.0
    # waiting: WARN in /diagnostics, saying what it waits for, and the services answer
    assert spin_until(probe.node, lambda: probe.diagnostics and probe.diagnostics[-1].status[0].level in (1, b"\x01")
                      and "lockstep: waiting" in probe.diagnostics[-1].status[0].message
                      and "answering t = 0.010000 s" in probe.diagnostics[-1].status[0].message, 5.0)
    assert probe.call(probe.pause, SetBool.Request(data=False)).success
    for value in (60.0, 70.0):
        probe.engine.publish(Float64(data=value))
    assert spin_until(probe.node, lambda: len(probe.torque) >= 31, 5.0)
    assert _quiet(probe, 0.5) == 31
    assert [m.effort[0] for m in probe.powertrain[11:21]] == [60.0] * 10  # each command holds for its period
    assert [m.effort[0] for m in probe.powertrain[21:31]] == [70.0] * 10
    # a stamped command that answers another state is refused and releases nothing
    stale = JointState(name=["engine_torque_cmd"], position=[80.0])
    stale.header.stamp.nanosec = 10_000_000
    pub = probe.node.create_publisher(JointState, "powertrain_cmd", 10)
    assert spin_until(probe.node, lambda: pub.get_subscription_count() > 0, 5.0)
    pub.publish(stale)
    assert _quiet(probe, 0.7) == 31
    fresh = JointState(name=["engine_torque_cmd", "gear_cmd"], position=[80.0, 3.0])
    fresh.header.stamp.nanosec = 30_000_000
    pub.publish(fresh)
    assert spin_until(probe.node, lambda: len(probe.torque) >= 41, 5.0), (len(probe.torque), probe.diagnostic_values())
    assert probe.powertrain[-1].effort[0] == 80.0
    assert spin_until(probe.node, lambda: "rejected powertrain_cmd: answers another state" in probe.diagnostic_values(), 3.0)
    assert node.stop(signal.SIGINT) == 0  # SIGINT while waiting


def _controller(*params: str) -> subprocess.Popen:
    args = [sys.executable, "-m", "clutch_damper_ros.ros.controller_node", "--ros-args"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)


def test_a_controller_that_stops_answering_is_waited_for_and_one_that_comes_back_resumes(probe, start_node, tmp_path):
    node = start_node("lockstep:=true", "lockstep_timeout_s:=0.5", "real_time_factor:=0.0", "record.enabled:=true",
                      f"record.path:={tmp_path}")
    probe.connect()
    controller = _controller()
    try:
        assert spin_until(probe.node, lambda: len(probe.torque) > 200, 30.0)  # the loop runs
        controller.send_signal(signal.SIGKILL)
        controller.wait(timeout=10)
        held = _quiet(probe, 1.0)
        assert _quiet(probe, 1.0) == held  # no time advance without it
        assert spin_until(probe.node, lambda: probe.diagnostics and "lockstep: waiting" in
                          probe.diagnostics[-1].status[0].message, 5.0)
        assert probe.call(probe.pause, SetBool.Request(data=False)).success  # responsive while waiting
        controller = _controller()  # comes back: the node offers it the state it waits at
        assert spin_until(probe.node, lambda: len(probe.torque) > held + 200, 30.0)
    finally:
        controller.send_signal(signal.SIGINT)
        controller.wait(timeout=10)
    assert node.stop(signal.SIGINT) == 0
    # the bag has every tick once: none lost or skipped across the restart (a slow subscriber such
    # as this probe may miss some: the node's outputs keep the last 100 for it)
    stamps = [cdr.decode_wrench_stamped(m.data)[0] for m in read_bag(closed_loop.newest_bag(tmp_path), {"/damper/torque"})]
    assert stamps == [k * 1_000_000 for k in range(len(stamps))] and len(stamps) > held + 150


def _outputs(folder) -> dict[str, list[bytes]]:
    keep = {"/damper/torque", "/damper/torque_turbine_side", "/damper/elements", "/powertrain/joint_states", "/clock"}
    out: dict[str, list[bytes]] = {k: [] for k in keep}
    for m in read_bag(folder, keep):
        out[m.topic].append(m.data)
    return out


def test_lockstep_loop_equals_the_in_process_loop_and_repeats_byte_for_byte_with_a_shift(tmp_path, ros):
    runs = [closed_loop.run(tmp_path / f"run{k}", "anti_jerk", "lockstep", period_ticks=10, duration_s=0.8,
                            profile="tip_in_shift", figure=False, quiet=True,
                            node_params=("rerun:=save",) if k else ()) for k in range(2)]
    for summary in runs:
        assert summary["identical_to_in_process"], summary["max_torque_deviation_from_in_process_nm"]
    a, b = (_outputs(s["bag"]) for s in runs)
    assert all(len(a[k]) == 801 for k in a)
    assert a == b  # every recorded output, byte for byte (the second run with the Rerun view on)
    from clutch_damper_ros.recording.replay import resimulate
    from test.visual.rrd import verify

    assert resimulate(runs[0]["bag"]).identical  # the lockstep bag re-simulates bit for bit
    verify(Path(runs[1]["bag"] + ".rrd"))  # the live view, saved beside the bag
    gears = [cdr.decode_joint_state(m.data)[3][-1] for m in read_bag(runs[0]["bag"], {"/clutch_damper/applied_inputs"})]
    assert 3.0 in gears and 4.0 in gears  # the shift is in the run
    last = cdr.decode_joint_state(a["/powertrain/joint_states"][-1])
    from clutch_damper_ros.model import load_parameters
    assert last[4][2] == pytest.approx(load_parameters().overall_ratio(4) * last[4][3], rel=0.01)  # in 4th (3rd: 33 % off)


def test_a_node_parameter_reaches_the_node_and_its_in_process_twin(tmp_path, ros):
    """node-bench --lockstep --node-param measured the default node while it said otherwise (the
    option was dropped): the parameter must change the run, in the node and in its twin alike."""
    stiff = closed_loop.run(tmp_path / "stiff", "open_loop", "lockstep", period_ticks=10, duration_s=0.3, figure=False,
                            quiet=True, node_params=("arc_spring.rate_n_per_m:=40000.0",))
    assert stiff["identical_to_in_process"], stiff["max_torque_deviation_from_in_process_nm"]
    default = closed_loop.run(tmp_path / "default", "open_loop", "lockstep", period_ticks=10, duration_s=0.3,
                              figure=False, quiet=True)
    assert abs(stiff["closed_loop"]["peak_damper_torque_nm"] - default["closed_loop"]["peak_damper_torque_nm"]) > 1.0


def test_node_bench_refuses_options_its_mode_would_drop(capsys):
    from clutch_damper_ros.cli import main

    assert main(["node-bench", "--lockstep", "--params-file", "config/dmf.yaml"]) == 2
    assert "--params-file is taken by the plain node bench only" in capsys.readouterr().err
    assert main(["node-bench", "--lockstep", "--record"]) == 2
    assert "not with --record or --rerun" in capsys.readouterr().err


def test_the_anti_jerk_controller_damps_the_tip_in(tmp_path, ros):
    summary = closed_loop.run(tmp_path, "anti_jerk", "lockstep", period_ticks=1, duration_s=0.6, figure=True, quiet=True,
                              rerun=True)
    closed, opened = summary["closed_loop"], summary["open_loop"]
    assert summary["identical_to_in_process"]
    assert list(summary["command_delay_ticks"]) == ["0"]  # every command took effect at the tick it answers
    assert opened["peak_damper_torque_nm"] > 140.0 and opened["residual_peak_to_peak_nm"] > 10.0  # what it starts from
    assert closed["peak_damper_torque_nm"] <= 105.0  # the targets
    assert closed["time_to_90_percent_s"] <= 0.1
    assert closed["residual_peak_to_peak_nm"] <= 1.0
    assert abs(closed["final_damper_torque_nm"] - 100.0) < 0.5  # the feedforward delivers the demand itself
    assert (tmp_path / "closed_loop.png").stat().st_size > 10_000
    # the Rerun view: open and closed loop on the same axes, as the bag has them
    from test.visual.rrd import series, table, verify

    verify(tmp_path / "closed_loop.rrd")
    t = table(tmp_path / "closed_loop.rrd")
    _, opened_torque = series(t, "/compared/damper_torque:Scalars:scalars", 0)
    _, closed_torque = series(t, "/compared/damper_torque:Scalars:scalars", 1)
    assert opened_torque.max() == pytest.approx(opened["peak_damper_torque_nm"], abs=1e-9)
    assert closed_torque.max() == pytest.approx(closed["peak_damper_torque_nm"], abs=1e-9)


def test_the_designed_controller_in_lockstep_equals_the_in_process_loop_through_a_shift(tmp_path, ros, params):
    from clutch_damper_ros.control.design import design_schedule

    schedule = design_schedule(params, [3, 4], 1e-3).save(tmp_path / "schedule.json")
    summary = closed_loop.run(tmp_path / "run", "designed", "lockstep", period_ticks=1, duration_s=1.0,
                              profile="tip_in_shift", figure=False, quiet=True, schedule_file=schedule)
    assert summary["identical_to_in_process"], summary["max_torque_deviation_from_in_process_nm"]
    assert summary["closed_loop"]["peak_damper_torque_nm"] <= 102.0  # the tip-in before the shift
    gears = [cdr.decode_joint_state(m.data)[3][-1] for m in read_bag(summary["bag"], {"/clutch_damper/applied_inputs"})]
    assert 3.0 in gears and 4.0 in gears  # the shift is in the run


class _TorqueOnlyController:
    """A controller as a new user writes one: it subscribes to ``damper/torque`` alone, and answers
    each state on its period once (by stamp) with ``engine_torque_cmd``, ``periods`` of them; it
    leaves once it has seen the state after its last answer (so that answer was not lost)."""

    def __init__(self, ros, name: str, period_ns: int, periods: int):
        from geometry_msgs.msg import WrenchStamped

        from clutch_damper_ros.ros.node import COMMAND_QOS

        self.node = ros.create_node(name)
        self.period_ns, self.periods, self.answered, self.held, self.latest = period_ns, periods, [], [], -1
        self.node.create_subscription(WrenchStamped, "damper/torque", self._on_torque, QOS)
        self.pub = self.node.create_publisher(Float64, "engine_torque_cmd", COMMAND_QOS)

    def _on_torque(self, msg) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.latest = max(self.latest, stamp)
        if stamp % self.period_ns == 0 and stamp not in self.answered and len(self.answered) < self.periods:
            self.answered.append(stamp)
            self.held.append(Float64(data=20.0))
        while self.held and self.pub.get_subscription_count() > 0:
            self.pub.publish(self.held.pop(0))

    def served(self, timeout: float) -> bool:
        def done():
            while self.held and self.pub.get_subscription_count() > 0:
                self.pub.publish(self.held.pop(0))
            return len(self.answered) == self.periods and self.latest > self.answered[-1]
        return spin_until(self.node, done, timeout)


@pytest.mark.parametrize("period", [1, 10])
def test_a_controller_that_listens_to_one_topic_only_and_joins_late_is_served_every_time(ros, start_node, period):
    """The first joins right after the node started (the t = 0 state may go out before discovery
    matched); each next one joins while the node waits at the state its predecessor left."""
    served = []
    for run in range(2):
        node = start_node("lockstep:=true", f"lockstep_period_ticks:={period}", "real_time_factor:=0.0")
        stamps = []
        for k in range(3):
            controller = _TorqueOnlyController(ros, f"torque_only_{period}_{run}_{k}", period * 1_000_000, 4)
            served.append(controller.served(60.0 if k == 0 else 15.0))  # the first waits for the node to start
            stamps += controller.answered
            controller.node.destroy_node()
        assert node.stop(signal.SIGINT) == 0
        step = period * 1_000_000
        assert stamps == [j * step for j in range(len(stamps))]  # every awaited state answered once, in order
    assert served == [True] * 6
