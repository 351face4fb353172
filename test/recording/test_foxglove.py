"""Foxglove's MCAP reader (@mcap/core, TypeScript, run with Node.js) opens the bags too."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.recording.bag import bag_files, read_metadata
from clutch_damper_ros.recording.mcap_file import repair_file
from clutch_damper_ros.recording.offline import record_scenario

HERE = Path(__file__).parent / "foxglove"


def _foxglove(path: Path) -> dict:
    if shutil.which("node") is None or not (HERE / "node_modules" / "@mcap" / "core").is_dir():
        pytest.skip("Node.js or @mcap/core missing (`make` installs them with npm)")
    done = subprocess.run(["node", str(HERE / "read_mcap.js"), str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_foxglove_reads_every_message_of_an_offline_bag_in_order(tmp_path):
    folder = tmp_path / "bag"
    record_scenario(load_parameters().with_overrides({"scenario": "paper_step"}), folder)
    seen = _foxglove(bag_files(folder)[0])
    expected = {t["topic_metadata"]["name"]: t["message_count"]
                for t in read_metadata(folder)["topics_with_message_count"] if t["message_count"]}
    assert seen["profile"] == "ros2" and seen["ordered"]
    assert seen["counts"] == expected and seen["statistics"] == sum(expected.values())
    assert seen["schemas"]["/damper/torque"] == "geometry_msgs/msg/WrenchStamped"


def test_foxglove_reads_a_repaired_file(tmp_path):
    import os

    folder = tmp_path / "bag"
    record_scenario(load_parameters().with_overrides({"scenario": "paper_step", "record.flush_interval_s": 0.1}),
                    folder)
    path = bag_files(folder)[0]
    os.truncate(path, path.stat().st_size * 2 // 3)  # as a crash would leave it
    kept = repair_file(path).summary.message_count
    seen = _foxglove(path)
    assert 0 < seen["statistics"] == sum(seen["counts"].values()) == kept < 3002
