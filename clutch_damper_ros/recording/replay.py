"""Replay a recorded bag: into ROS with its original timing, or back through the model.

``resimulate`` (no ROS import) feeds the recorded applied inputs, resets and parameter changes
into `model.live.LiveRun` with the recorded parameters and compares every output topic, tick by
tick, with what was recorded.  ``publish`` (needs rclpy) plays the topics into ROS as
``ros2 bag play`` would.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .. import __version__
from ..runs.live import LiveRun, TickInputs
from ..model.parameters import parse_parameters
from . import cdr
from .bag import BagError, read_bag
from .recorder import COMPARED_TOPICS, DIVERGENCE_EVENT, TickEncoder, recorded_run, topic_keys


@dataclass
class TopicComparison:
    topic: str
    compared: int = 0
    identical_bytes: int = 0
    max_deviation: float = 0.0  # largest |recorded - re-simulated| over every field of the topic

    def line(self) -> str:
        return (f"{self.topic:<32} {self.compared:>8} messages  max deviation {self.max_deviation:.3g}  "
                f"bytes identical {self.identical_bytes}/{self.compared}")


@dataclass
class Resimulation:
    recorded_version: str
    added_keys: str = ""  # keys the bag's parameters predate, taken with their old meaning
    profile: str = ""  # a profile run's profile: the bag's own copy (name and SHA-256)
    topics: dict[str, TopicComparison] = field(default_factory=dict)
    ticks: int = 0
    unmatched: int = 0  # recorded outputs without a re-simulated counterpart, or the other way

    @property
    def identical(self) -> bool:
        return self.unmatched == 0 and all(c.identical_bytes == c.compared for c in self.topics.values()) \
            and self.ticks > 0

    def report(self) -> str:
        lines = [f"re-simulated {self.ticks} ticks (recorded with clutch_damper_ros {self.recorded_version}, "
                 f"re-simulated with {__version__})"]
        if self.added_keys:
            from ..model.parameters import ADDED_KEYS

            lines.append("recorded before these keys existed, taken as they were then: " + ", ".join(
                f"{k} = {ADDED_KEYS.get(k, 'made of the inertia.*, shaft.* and tyre.* keys (model/stages.py)')}"
                for k in self.added_keys.split(", ")))
        if self.profile:
            lines.append(f"profile: the bag's own copy of {self.profile}")
        lines += [c.line() for c in self.topics.values()]
        lines.append("identical: the re-simulation reproduces the recording bit for bit" if self.identical
                     else f"NOT identical ({self.unmatched} unmatched messages)")
        return "\n".join(lines)


def _values(key: str, data: bytes) -> np.ndarray:
    if key in ("torque", "torque_turbine"):
        t, _, force, torque = cdr.decode_wrench_stamped(data)
        return np.concatenate([[t * 1e-9], force, torque])
    t, _, _, p, v, e = cdr.decode_joint_state(data)
    return np.concatenate([[t * 1e-9], p, v, e])


def _inputs(data: bytes) -> TickInputs:
    _, _, names, position, _, _ = cdr.decode_joint_state(data)
    values = dict(zip(names, position))
    gear, clutch, pedal = values.get("gear_cmd"), values.get("clutch_cmd"), values.get("pedal_cmd")
    return TickInputs(float(values["engine_torque_cmd"]), float(values["resistance_torque_cmd"]),
                      None if gear is None else int(gear), None if clutch is None else float(clutch),
                      None if pedal is None else float(pedal))


def resimulate(folder: str | Path) -> Resimulation:
    run, params = recorded_run(folder)
    live = LiveRun(params)
    encoder = TickEncoder(live.coil_names, live.clutch is not None, live.body_names)
    result = Resimulation(recorded_version=run.get("version", "?"), added_keys=run.get("added_keys", ""),
                          profile=(f"{run['profile_name']} (SHA-256 {run['profile_sha256'][:12]})"
                                   if "profile_text" in run else ""))
    by_name = topic_keys(folder)
    for key in COMPARED_TOPICS:
        result.topics[key] = TopicComparison(next((n for n, k in by_name.items() if k == key), key))
    inputs = TickInputs(0.0, 0.0, None)
    expected: dict[str, bytes] = {}
    for message in read_bag(folder):
        key = by_name.get(message.topic)
        if key == "applied":
            inputs = _inputs(message.data)
        elif key == "events":
            text = cdr.decode_string(message.data)
            if text == "reset":
                live.build()
            elif text == DIVERGENCE_EVENT:  # the tick that diverged published nothing: run it again here
                result.unmatched += len(expected)
                expected = {}
                if live.tick(inputs) is None:
                    result.unmatched += 1
            elif text.startswith("parameters\n"):
                live.apply_parameters(parse_parameters(yaml.safe_load(text.split("\n", 1)[1]),
                                                       f"{folder} (recorded parameter change)"))
        elif key == "torque":
            result.unmatched += len(expected)
            # a lockstep node publishes the state it waits at (t = 0, after a reset) without a tick
            if cdr.decode_wrench_stamped(message.data)[0] != live.time_ns:
                if live.tick(inputs) is not None:
                    result.unmatched += 1  # diverged here but not in the recording
                result.ticks += 1
            turbine, elements, powertrain, _ = encoder.rest(live)
            expected = {"torque": encoder.damper_torque(live), "torque_turbine": turbine, "elements": elements,
                        "powertrain": powertrain}
        if key in COMPARED_TOPICS:
            mine = expected.pop(key, None)
            comparison = result.topics[key]
            if mine is None:
                result.unmatched += 1
                continue
            comparison.compared += 1
            if mine == message.data:
                comparison.identical_bytes += 1
            else:
                a, b = _values(key, message.data), _values(key, mine)
                deviation = float(np.max(np.abs(a - b))) if a.shape == b.shape else float("inf")
                comparison.max_deviation = max(comparison.max_deviation, deviation)
    result.unmatched += len(expected)
    return result


# --- into ROS --------------------------------------------------------------------------------
def _message_class(msgtype: str):
    import importlib

    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


@dataclass
class PlaybackReport:
    published: int
    loops: int
    lateness_p50_ms: float
    lateness_p99_ms: float
    lateness_max_ms: float

    def report(self) -> str:
        return (f"published {self.published} messages ({self.loops} pass{'es' if self.loops != 1 else ''}); "
                f"lateness against the recorded timing p50 {self.lateness_p50_ms:.3f} ms, "
                f"p99 {self.lateness_p99_ms:.3f} ms, max {self.lateness_max_ms:.3f} ms")


def publish(folder: str | Path, rate: float = 1.0, loop: bool = False, topics: set[str] | None = None,
            clock_hz: float = 0.0, start_delay_s: float = 1.0, max_loops: int | None = None,
            wait_for_subscribers_s: float = 0.0,
            node_name: str = "clutch_damper_replay") -> PlaybackReport:
    """Play the bag into ROS with its original timing (``rate`` scales it); as ``ros2 bag play``."""
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    if rate <= 0.0:
        raise BagError("--rate must be > 0")
    messages = [m for m in read_bag(folder, topics)]
    if clock_hz > 0.0:
        messages = [m for m in messages if m.topic != "/clock"]  # the generated clock replaces it
    if not messages:
        raise BagError(f"{folder}: nothing to play" + (f" on {sorted(topics)}" if topics else ""))
    messages.sort(key=lambda m: m.log_time_ns)  # stable: equal times keep their recorded order
    own_context = not rclpy.ok()
    if own_context:
        rclpy.init()
    node = rclpy.create_node(node_name)
    publishers = {}
    for m in messages:
        if m.topic not in publishers:
            durable = m.topic.endswith("/events")
            qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if durable else DurabilityPolicy.VOLATILE)
            publishers[m.topic] = node.create_publisher(_message_class(m.msgtype), m.topic, qos)
    clock_pub = node.create_publisher(Clock, "/clock", 10) if clock_hz > 0.0 else None
    clock_encoder = cdr.ClockEncoder()
    time.sleep(start_delay_s)  # discovery
    deadline = time.monotonic() + wait_for_subscribers_s
    while time.monotonic() < deadline and any(p.get_subscription_count() == 0 for p in publishers.values()):
        time.sleep(0.02)
    first = messages[0].log_time_ns
    lateness: list[float] = []
    published, loops = 0, 0
    try:
        while True:
            start = time.monotonic()
            next_clock = 0.0
            for m in messages:
                due = start + (m.log_time_ns - first) * 1e-9 / rate
                while True:
                    now = time.monotonic()
                    if clock_pub is not None and now >= start + next_clock:
                        clock_pub.publish(clock_encoder.encode(first + int((now - start) * rate * 1e9)))
                        next_clock += 1.0 / clock_hz
                    wait = due - now
                    if wait <= 0.0:
                        break
                    wake = min(due, start + next_clock) if clock_pub is not None else due
                    time.sleep(max(0.0, min(wait, wake - now)) if wake > now else 0.0)
                try:
                    publishers[m.topic].publish(m.data)
                except RCLError:
                    if rclpy.ok():
                        raise
                    break  # interrupted: the context is gone
                lateness.append((time.monotonic() - due) * 1e3)
                published += 1
            loops += 1
            if not rclpy.ok():
                break
            if not loop or (max_loops is not None and loops >= max_loops) or not rclpy.ok():
                break
        if rclpy.ok():
            for pub in publishers.values():  # reliable subscribers get the last messages before we go
                pub.wait_for_all_acked(Duration(seconds=2.0))
    finally:
        node.destroy_node()
        if own_context:
            rclpy.try_shutdown()
    late = np.array(lateness) if lateness else np.zeros(1)
    return PlaybackReport(published, loops, float(np.percentile(late, 50)), float(np.percentile(late, 99)),
                          float(late.max()))
