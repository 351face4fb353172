"""Real DDS: the node as its own process, a probe node in the test, an isolated domain."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

DOMAIN = str(10 + os.getpid() % 200)  # one domain per test run; parallel runs never meet
os.environ["ROS_DOMAIN_ID"] = DOMAIN
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

rclpy = pytest.importorskip("rclpy")  # the ROS wheels are in requirements-ros.txt


@pytest.fixture(scope="session")
def ros():
    rclpy.init()
    yield rclpy
    rclpy.try_shutdown()


class NodeProcess:
    def __init__(self, *params: str, params_files: tuple = ()):
        args = [sys.executable, "-m", "clutch_damper_ros.ros.node", "--ros-args"]
        for f in params_files:
            args += ["--params-file", str(f)]
        for p in params:
            args += ["-p", p]
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    def stop(self, sig=signal.SIGINT, timeout=10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        return self.proc.wait(timeout=timeout)

    def output(self) -> str:
        return self.proc.stdout.read() if self.proc.poll() is not None else ""


@pytest.fixture
def start_node():
    started: list[NodeProcess] = []

    def start(*params: str, params_files: tuple = ()) -> NodeProcess:
        node = NodeProcess(*params, params_files=params_files)
        started.append(node)
        return node

    yield start
    for node in started:
        if node.proc.poll() is None:
            node.proc.kill()
            node.proc.wait()


def spin_until(node, condition, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)
        if condition():
            return True
    return condition()


# --- the probe: a node in the test process that subscribes to every output --------------------
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64, Int32  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402


QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def _t(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


# --- a node's bag, read by an independent reader (rosbags): every message the node published,
# where a subscriber in this process may fall behind a loaded machine and miss some ----------
def bag_in(root):
    """The one bag folder the node wrote under ``root``."""
    bags = [p for p in root.iterdir() if p.is_dir()]
    assert len(bags) == 1, bags
    return bags[0]


def read_topic(folder, topic: str) -> list:
    """(log time, message) of every message on ``topic`` in the bag ``folder``."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [(t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages(connections=conns)]


class Probe:
    """Subscribes to every output, publishes commands, calls the services."""

    def __init__(self, ros, name="probe"):
        self.node = ros.create_node(name)
        self.torque, self.turbine, self.elements, self.powertrain, self.diagnostics = [], [], [], [], []
        self.node.create_subscription(WrenchStamped, "damper/torque", self.torque.append, QOS)
        self.node.create_subscription(WrenchStamped, "damper/torque_turbine_side", self.turbine.append, QOS)
        self.node.create_subscription(JointState, "damper/elements", self.elements.append, QOS)
        self.node.create_subscription(JointState, "powertrain/joint_states", self.powertrain.append, QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, 10)
        self.engine = self.node.create_publisher(Float64, "engine_torque_cmd", 10)
        self.resistance = self.node.create_publisher(Float64, "resistance_torque_cmd", 10)
        self.gear = self.node.create_publisher(Int32, "gear_cmd", 10)
        self.clutch = self.node.create_publisher(Float64, "clutch_cmd", 10)
        self.pedal = self.node.create_publisher(Float64, "pedal_cmd", 10)
        self.pause = self.node.create_client(SetBool, "clutch_damper/pause")
        self.reset = self.node.create_client(Trigger, "clutch_damper/reset")

    def connect(self):
        assert self.pause.wait_for_service(timeout_sec=60.0), "the node's services never appeared"
        assert spin_until(self.node, lambda: self.node.count_publishers("damper/torque") > 0
                          and self.engine.get_subscription_count() > 0, 10.0)
        spin_until(self.node, lambda: False, 0.5)  # let the matching settle both ways

    def call(self, client, request):
        future = client.call_async(request)
        assert spin_until(self.node, future.done, 10.0)
        return future.result()

    def diagnostic_values(self) -> dict[str, str]:
        return {kv.key: kv.value for kv in self.diagnostics[-1].status[0].values}

    def destroy(self):
        self.node.destroy_node()


@pytest.fixture
def probe(ros, start_node):
    # after start_node, so torn down before it: the probe leaves while the nodes still publish.
    # Destroyed after a node it subscribes to had stopped, its subscriptions raced Fast DDS's
    # thread that reports the gone participant, and rclpy's destroy_node segfaulted the test
    # process (ros2/rclpy#663; once, at the full-disk test's teardown)
    p = Probe(ros)
    yield p
    p.destroy()


