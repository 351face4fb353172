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
                "node_cpu_fraction_of_one_core", "latency_p99_ms", "node_latency_p99_ms",
                "tracking_at_source_max_deviation_ms", "node_tick_lateness_max_ms"):
        assert key in report
    assert 0.0 <= report["baseline_bare_loop_lateness_p99_ms"] <= report["baseline_bare_loop_lateness_max_ms"]
    # what a loaded machine still gives: 662 of the nominal once in a CI run beside two studies
    # (a bench that measures loss must not demand a loss-free machine)
    assert report["messages_received"] > 100 and 0.0 < report["messages_fraction"] <= 1.0
    assert report["commands_seen_applied"] > 10


def test_adapter_bench_reports_recording_and_rerun_overheads_bag_size_and_replay_timing(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "recording_bench.json"
    done = subprocess.run([sys.executable, "-m", "clutch_damper_ros.cli", "node-bench", "--record", "--rerun", "--duration", "2",
                           "--json", str(out)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    report = json.loads(out.read_text())
    for key in ("node_cpu_without_adapters", "node_cpu_with_recording", "recording_cpu_overhead_of_one_core",
                "bag_mib_per_simulated_minute", "replay_timing_p99_deviation_ms", "rerun_cpu_overhead_of_one_core",
                "rrd_mib_per_simulated_minute"):
        assert key in report
    assert report["bag_messages"] > 4 * 1500 and report["bag_mib_per_simulated_minute"] > 0
    assert report["replay_messages_received"] == report["replay_messages_recorded"] > 1500
