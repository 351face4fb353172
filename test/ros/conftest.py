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
    def __init__(self, *params: str):
        args = [sys.executable, "-m", "clutch_damper_ros.ros.node", "--ros-args"]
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

    def start(*params: str) -> NodeProcess:
        node = NodeProcess(*params)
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
