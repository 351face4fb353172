"""The shipped node benchmark runs and reports every figure (speed itself is not asserted here)."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("rclpy")


def test_node_bench_reports_its_figures(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "node_bench.json"
    done = subprocess.run([sys.executable, "-m", "clutch_damper_ros.cli", "node-bench", "--duration", "3",
                           "--json", str(out)], capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stdout + done.stderr
    report = json.loads(out.read_text())
    for key in ("tracking_max_deviation_ms", "tracking_drift_ppm", "messages_fraction",
                "node_cpu_fraction_of_one_core", "latency_p99_ms"):
        assert key in report
    assert report["messages_received"] > 1000 and report["commands_seen_applied"] > 10
