"""`clutch-damper node-bench`: the live node measured from a separate subscriber process.

The node runs as its own process (real_time_factor 1, publish_rate_hz 1000 by default); this
process subscribes and commands, and reports:
- tracking: simulated time against wall time (offset removed), its worst deviation and drift;
- messages received against the nominal count;
- CPU used by the node process, from /proc (fraction of one core);
- latency from a command's send time to the arrival of the first damper torque computed with
  it: the `damper/torque` of the tick whose `powertrain/joint_states` reports that engine
  torque as applied.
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


def run(duration_s: float, publish_rate_hz: float = 1000.0, command_period_s: float = 0.1,
        json_path: Path | None = None) -> dict:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    from std_srvs.srv import SetBool

    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    node_proc = subprocess.Popen([sys.executable, "-m", "clutch_damper_ros.ros.node", "--ros-args",
                                  "-p", "real_time_factor:=1.0", "-p", f"publish_rate_hz:={publish_rate_hz}",
                                  "-p", "start_paused:=true"])
    rclpy.init()
    node = rclpy.create_node("clutch_damper_bench")
    received: list[tuple[float, float, float]] = []  # (wall receive, sim stamp, applied torque)

    def on_state(msg: JointState) -> None:
        received.append((time.monotonic(), msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, msg.effort[0]))

    torque_arrivals: dict[float, float] = {}  # sim stamp -> wall arrival of damper/torque

    def on_torque(msg: WrenchStamped) -> None:
        torque_arrivals[round(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, 6)] = time.monotonic()

    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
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
    finally:
        node_proc.send_signal(2)
        try:
            node_proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            node_proc.kill()
        node.destroy_node()
        rclpy.try_shutdown()

    rx = np.array(received)
    in_window = rx[(rx[:, 0] >= wall0)]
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
        "duration_s": wall,
        "publish_rate_hz": publish_rate_hz,
        "tracking_max_deviation_ms": float(np.abs(deviation).max() * 1e3),
        "tracking_p99_deviation_ms": float(np.percentile(np.abs(deviation), 99) * 1e3),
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
    for key, value in report.items():
        print(f"{key:>32}: {value:.4g}" if isinstance(value, float) else f"{key:>32}: {value}")
    if json_path:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(report, indent=2) + "\n")
    return report
