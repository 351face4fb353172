"""`clutch-damper node-bench`: the live node measured from a separate subscriber process.

The node runs as its own process (real_time_factor 1, publish_rate_hz 1000 by default); this
process subscribes and commands, and reports:
- tracking: simulated time against wall time (offset removed), its worst deviation and drift,
  at arrival here and at the node's publication (the DDS source timestamp);
- messages received against the nominal count;
- CPU used by the node process, from /proc (fraction of one core);
- latency from a command's send time to the arrival of the first damper torque computed with
  it: the `damper/torque` of the tick whose `powertrain/joint_states` reports that engine
  torque as applied (two DDS hops included);
- the node's own figures from its last /diagnostics: command arrival in the node to that
  damper torque published, and how late each tick starts against the steady clock;
- a baseline measured first in the same session: how late a bare Python 1 kHz sleep loop
  (no ROS, no model) starts its ticks on this machine.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def bare_loop_lateness(duration_s: float, rate_hz: float = 1000.0) -> tuple[float, float]:
    """Baseline: a bare Python loop that only sleeps to a 1 kHz schedule, in its own process
    (no ROS, no model): how late its ticks start here (p99, max) [ms].  What the node cannot beat
    on this machine."""
    code = ("import time,sys\nlate=[];t=time.monotonic();end=t+%r\nwhile t<end:\n t+=%r\n d=t-time.monotonic()\n"
            " if d>0: time.sleep(d)\n late.append(time.monotonic()-t)\nlate.sort()\n"
            "print(late[int(0.99*len(late))]*1e3, late[-1]*1e3)") % (duration_s, 1.0 / rate_hz)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=duration_s + 60)
    p99, worst = (float(v) for v in out.stdout.split())
    return p99, worst


def run(duration_s: float, publish_rate_hz: float = 1000.0, command_period_s: float = 0.1,
        json_path: Path | None = None, node_params: tuple[str, ...] = (), quiet: bool = False,
        baseline_s: float | None = None, params_file: Path | None = None) -> dict:
    """The node measured for ``duration_s``; first (unless ``baseline_s`` is 0) a bare 1 kHz loop
    for ``baseline_s`` (default: a quarter of the duration, at most 15 s) as the machine's baseline."""
    baseline_s = min(15.0, duration_s / 4) if baseline_s is None else baseline_s
    baseline = bare_loop_lateness(baseline_s) if baseline_s > 0 else (float("nan"), float("nan"))
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    from std_srvs.srv import SetBool

    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    node_proc = subprocess.Popen([sys.executable, "-m", "clutch_damper_ros.ros.node", "--ros-args",
                                  *(("--params-file", str(params_file)) if params_file else ()),
                                  "-p", "real_time_factor:=1.0", "-p", f"publish_rate_hz:={publish_rate_hz}",
                                  "-p", "start_paused:=true", *(a for p in node_params for a in ("-p", p))])
    rclpy.init()
    node = rclpy.create_node("clutch_damper_bench")
    received: list[tuple[float, float, float]] = []  # (wall receive, sim stamp, applied torque)

    sources: list[int] = []  # DDS source timestamp: the node's wall clock when it published

    def on_state(msg: JointState, info) -> None:
        received.append((time.monotonic(), msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, msg.effort[0]))
        sources.append(info["source_timestamp"])

    torque_arrivals: dict[float, float] = {}  # sim stamp -> wall arrival of damper/torque

    def on_torque(msg: WrenchStamped) -> None:
        torque_arrivals[round(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, 6)] = time.monotonic()

    diagnostics: list = []
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 10)
    node.create_subscription(JointState, "powertrain/joint_states", on_state, qos)
    node.create_subscription(WrenchStamped, "damper/torque", on_torque, qos)
    command = node.create_publisher(Float64, "engine_torque_cmd", 10)
    pause = node.create_client(SetBool, "clutch_damper/pause")
    try:
        if not pause.wait_for_service(timeout_sec=60.0):
            raise RuntimeError("the node did not come up")
        end = time.monotonic() + 5.0
        while (node.count_publishers("powertrain/joint_states") == 0 or command.get_subscription_count() == 0) \
                and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        future = pause.call_async(SetBool.Request(data=False))
        rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
        cpu0, wall0 = _cpu_seconds(node_proc.pid), time.monotonic()
        sent: dict[float, float] = {}
        next_command = wall0 + 0.5
        k = 0
        while time.monotonic() - wall0 < duration_s:
            now = time.monotonic()
            if now >= next_command:
                k += 1
                value = 20.0 + (k % 2) * 10.0 + k * 1e-6  # unique, stays well inside the limits
                sent[value] = time.monotonic()
                command.publish(Float64(data=value))
                next_command += command_period_s
            rclpy.spin_once(node, timeout_sec=0.0005)
        cpu = _cpu_seconds(node_proc.pid) - cpu0
        wall = time.monotonic() - wall0
        count = len(diagnostics)
        end = time.monotonic() + 1.5  # one more /diagnostics: the node's own timing figures
        while len(diagnostics) == count and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        node_proc.send_signal(2)
        try:
            node_proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            node_proc.kill()
        node.destroy_node()
        rclpy.try_shutdown()

    rx = np.array(received)
    window = rx[:, 0] >= wall0
    in_window = rx[window]
    sent_at = np.array(sources, dtype=np.int64)[window]
    at_source = (in_window[:, 1] - in_window[0, 1]) - (sent_at - sent_at[0]) * 1e-9
    at_source -= np.median(at_source)
    deviation = (in_window[:, 1] - in_window[0, 1]) - (in_window[:, 0] - in_window[0, 0])
    deviation -= np.median(deviation)
    drift = np.polyfit(in_window[:, 0] - in_window[0, 0], in_window[:, 1] - in_window[0, 1], 1)[0] - 1.0
    span_sim = in_window[-1, 1] - in_window[0, 1]
    expected = int(round(span_sim * publish_rate_hz)) + 1
    # the tick that first applied a command: its damper/torque message is the first output computed
    # with it (the node publishes damper/torque first in every tick)
    first_tick: dict[float, float] = {}
    for _, stamp, applied in rx:
        if applied in sent and applied not in first_tick:
            first_tick[applied] = round(stamp, 6)
    latencies = np.array([torque_arrivals[first_tick[v]] - sent[v] for v in first_tick if first_tick[v] in torque_arrivals])
    report = {
        "baseline_bare_loop_lateness_p99_ms": baseline[0],
        "baseline_bare_loop_lateness_max_ms": baseline[1],
        "duration_s": wall,
        "publish_rate_hz": publish_rate_hz,
        "tracking_max_deviation_ms": float(np.abs(deviation).max() * 1e3),
        "tracking_p99_deviation_ms": float(np.percentile(np.abs(deviation), 99) * 1e3),
        "tracking_at_source_max_deviation_ms": float(np.abs(at_source).max() * 1e3),
        "tracking_at_source_p99_deviation_ms": float(np.percentile(np.abs(at_source), 99) * 1e3),
        "tracking_drift_ppm": float(drift * 1e6),
        "messages_received": int(len(in_window)),
        "messages_nominal": expected,
        "messages_fraction": float(len(in_window) / expected),
        "node_cpu_fraction_of_one_core": float(cpu / wall),
        "commands_sent": len(sent),
        "commands_seen_applied": len(latencies),
        "latency_p50_ms": float(np.percentile(latencies, 50) * 1e3) if latencies.size else float("nan"),
        "latency_p99_ms": float(np.percentile(latencies, 99) * 1e3) if latencies.size else float("nan"),
        "latency_max_ms": float(latencies.max() * 1e3) if latencies.size else float("nan"),
    }
    # as the node itself measures it (arrival in the node -> damper torque published; tick start
    # against the steady clock), from its last /diagnostics
    own = {kv.key: kv.value for kv in diagnostics[-1].status[0].values} if diagnostics else {}
    for key, name in (("command latency in node p50 [ms]", "node_latency_p50_ms"),
                      ("command latency in node p99 [ms]", "node_latency_p99_ms"),
                      ("command latency in node max [ms]", "node_latency_max_ms"),
                      ("tick start lateness p99 [ms]", "node_tick_lateness_p99_ms"),
                      ("tick start lateness max [ms]", "node_tick_lateness_max_ms")):
        report[name] = float(own[key]) if key in own else float("nan")
    if not quiet:
        _print(report)
    if json_path:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(report, indent=2) + "\n")
    return report


def _print(report: dict) -> None:
    for key, value in report.items():
        print(f"{key:>36}: {value:.4g}" if isinstance(value, float) else f"{key:>36}: {value}")


def replay_timing(bag: Path, topic: str = "/damper/torque", rate: float = 1.0) -> dict:
    """Play ``bag`` with `clutch-damper replay --publish` in its own process; arrival times here
    against the recorded log times (offset removed): how well replay keeps the original timing."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from geometry_msgs.msg import WrenchStamped

    from ..recording.bag import read_bag

    log_times = np.array([m.log_time_ns for m in read_bag(bag, {topic})], dtype=np.int64)
    rclpy.init()
    node = rclpy.create_node("clutch_damper_replay_bench")
    arrivals: list[float] = []
    node.create_subscription(WrenchStamped, topic, lambda m: arrivals.append(time.monotonic()),
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    player = subprocess.Popen([sys.executable, "-m", "clutch_damper_ros.cli", "replay", str(bag), "--publish",
                               "--topics", topic, "--rate", str(rate), "--wait-for-subscribers", "30"],
                              stdout=subprocess.PIPE, text=True)
    try:
        while player.poll() is None or len(arrivals) < len(log_times):
            rclpy.spin_once(node, timeout_sec=0.01)
            if player.poll() is not None and len(arrivals) < len(log_times):
                end = time.monotonic() + 1.0
                while time.monotonic() < end and len(arrivals) < len(log_times):
                    rclpy.spin_once(node, timeout_sec=0.01)
                break
        player_report = player.stdout.read().strip()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    n = min(len(arrivals), len(log_times))
    scheduled = (log_times[:n] - log_times[0]) * 1e-9 / rate
    arrived = np.array(arrivals[:n]) - arrivals[0]
    deviation = arrived - scheduled
    deviation -= np.median(deviation)
    return {"replay_messages_received": n, "replay_messages_recorded": int(len(log_times)),
            "replay_timing_p99_deviation_ms": float(np.percentile(np.abs(deviation), 99) * 1e3),
            "replay_timing_max_deviation_ms": float(np.abs(deviation).max() * 1e3),
            "replay_player": player_report}


def adapter_bench(duration_s: float, record: bool = True, rerun: bool = False, json_path: Path | None = None,
                  node_params: tuple[str, ...] = ()) -> dict:
    """The node in the same session without adapters, then with the recorder and/or the Rerun view
    (saving an .rrd), each on its own; the recorded bag is then replayed into a subscriber.
    ``node_params`` (ROS ``KEY:=VALUE``) go to every one of those nodes."""
    import tempfile

    from ..recording.bag import bag_files, read_metadata

    plain = run(duration_s, quiet=True, baseline_s=0, node_params=node_params)
    report: dict = {"duration_s": duration_s, "node_cpu_without_adapters": plain["node_cpu_fraction_of_one_core"]}
    with tempfile.TemporaryDirectory(prefix="clutch_damper_bench_") as tmp:
        if record:
            rec_dir = Path(tmp) / "record"
            recorded = run(duration_s, quiet=True, baseline_s=0,
                           node_params=(*node_params, "record.enabled:=true", f"record.path:={rec_dir}"))
            bag = next(p for p in rec_dir.iterdir() if p.is_dir())
            size = sum(p.stat().st_size for p in bag_files(bag))
            info = read_metadata(bag)
            simulated_s = info["duration"]["nanoseconds"] * 1e-9
            timing = replay_timing(bag)
            report.update({
                "node_cpu_with_recording": recorded["node_cpu_fraction_of_one_core"],
                "recording_cpu_overhead_of_one_core": recorded["node_cpu_fraction_of_one_core"]
                - plain["node_cpu_fraction_of_one_core"],
                "messages_fraction_with_recording": recorded["messages_fraction"],
                "latency_p99_ms_with_recording": recorded["latency_p99_ms"],
                "bag_messages": info["message_count"],
                "bag_mib_per_simulated_minute": size / 2**20 / simulated_s * 60.0 if simulated_s > 0 else float("nan"),
                **{k: v for k, v in timing.items() if k != "replay_player"},
            })
        if rerun:
            view_dir = Path(tmp) / "rerun"
            viewed = run(duration_s, quiet=True, baseline_s=0,
                         node_params=(*node_params, "rerun:=save", f"record.path:={view_dir}"))
            rrd = next(view_dir.glob("*.rrd"))
            report.update({
                "node_cpu_with_rerun_view": viewed["node_cpu_fraction_of_one_core"],
                "rerun_cpu_overhead_of_one_core": viewed["node_cpu_fraction_of_one_core"]
                - plain["node_cpu_fraction_of_one_core"],
                "messages_fraction_with_rerun_view": viewed["messages_fraction"],
                "latency_p99_ms_with_rerun_view": viewed["latency_p99_ms"],
                "rrd_mib_per_simulated_minute": rrd.stat().st_size / 2**20 / duration_s * 60.0,
            })
    _print(report)
    if json_path:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(report, indent=2) + "\n")
    return report


def _last_diagnostics(folder: Path) -> dict[str, str]:
    from ..recording import cdr
    from ..recording.bag import read_bag

    last = None
    for m in read_bag(folder, {"/diagnostics"}):
        last = m.data
    return dict(cdr.decode_diagnostic_array(last)[1][0].values) if last is not None else {}


def lockstep_bench(duration_s: float = 5.0, json_path: Path | None = None, node_params: tuple[str, ...] = ()) -> dict:
    """The closed loop in lockstep with the controller in another process, at periods 1 and 10,
    beside the node running free (real_time_factor 0, no controller) in the same session: loop
    round trips per second, real-time factor, and where a period's wall time goes.
    ``node_params`` (ROS ``KEY:=VALUE``) go to the free node and the loop's, and to the loop's
    in-process twin."""
    import tempfile

    from . import closed_loop

    report: dict = {"simulated_s": duration_s}
    with tempfile.TemporaryDirectory() as tmp:
        env = closed_loop.ros_env()
        free = subprocess.run([sys.executable, "-m", "clutch_damper_ros.ros.node", "--ros-args", "-p",
                               "real_time_factor:=0.0", "-p", f"stop_after_s:={duration_s}", "-p", "record.enabled:=true",
                               "-p", f"record.path:={tmp}/free", *(a for p in node_params for a in ("-p", p))],
                              env=env, capture_output=True, text=True, timeout=600)
        if free.returncode != 0:
            raise RuntimeError(free.stdout[-2000:] + free.stderr[-2000:])
        _, wall = closed_loop.bag_run(closed_loop.newest_bag(Path(tmp) / "free"))
        report["free_running_real_time_factor"] = (wall.size - 1) * 1e-3 / (wall[-1] - wall[0])
        for period in (1, 10):
            summary = closed_loop.run(Path(tmp) / f"p{period}", "anti_jerk", "lockstep", period, duration_s,
                                      figure=False, quiet=True, node_params=node_params)
            diagnostics = _last_diagnostics(Path(summary["bag"]))
            report[f"period_{period}"] = {
                "real_time_factor": summary["real_time_factor"],
                "round_trips_per_s": summary["round_trips_per_s"],
                "identical_to_in_process": summary["identical_to_in_process"],
                "node_ticks_per_period_ms": float(diagnostics.get("lockstep per period: ticks, publishing included [ms]", "nan")),
                "node_waiting_per_period_ms": float(diagnostics.get("lockstep per period: waiting for the command [ms]", "nan")),
            }
    for period in (1, 10):
        r = report[f"period_{period}"]
        print(f"lockstep, period {period:>2}: {r['round_trips_per_s']:7.0f} round trips/s, real-time factor "
              f"{r['real_time_factor']:5.2f}; per period the node ticks {r['node_ticks_per_period_ms']:.3f} ms and waits "
              f"{r['node_waiting_per_period_ms']:.3f} ms for the command (DDS both ways + the controller); "
              f"identical to in-process: {r['identical_to_in_process']}")
    print(f"free-running node, same session: real-time factor {report['free_running_real_time_factor']:.2f}")
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(report, indent=2) + "\n")
    return report
