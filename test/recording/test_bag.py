"""Bag folders read back by two independent readers: rosbags (AnyReader) and the mcap library."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from clutch_damper_ros.recording import cdr
from clutch_damper_ros.recording.bag import BagError, BagWriter, bag_info, read_bag, repair_bag
from clutch_damper_ros.recording.mcap_file import scan_file

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T0 = 1_700_000_000_000_000_000


def _write(folder: Path, seconds: int = 3, **kwargs) -> int:
    enc = cdr.WrenchStampedEncoder("damper")
    with BagWriter(folder, metadata={"clutch_damper_ros": {"version": "test"}}, **kwargs) as w:
        torque = w.add_topic("/damper/torque", "geometry_msgs/msg/WrenchStamped")
        command = w.add_topic("/engine_torque_cmd", "std_msgs/msg/Float64")
        for i in range(1000 * seconds):
            w.write(torque, T0 + i * 1_000_000, enc.encode(i * 1_000_000, float(i)))
            if i % 100 == 50:
                w.write(command, T0 + i * 1_000_000, cdr.encode_float64(i / 10), T0 + i * 1_000_000 - 5)
            if i % 1000 == 999:
                w.flush()
        return w.message_count


def _rosbags_messages(folder: Path):
    with AnyReader([folder], default_typestore=TYPESTORE) as reader:
        return [(c.topic, c.msgtype, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]


def test_both_readers_see_every_message_in_time_order_with_types_and_values(tmp_path):
    folder = tmp_path / "bag"
    assert _write(folder) == 3030
    msgs = _rosbags_messages(folder)
    assert len(msgs) == 3030
    times = [t for _, _, t, _ in msgs]
    assert times == sorted(times) and times[0] == T0
    torques = [m.wrench.torque.z for topic, _, _, m in msgs if topic == "/damper/torque"]
    assert torques == [float(i) for i in range(3000)]
    assert {(topic, msgtype) for topic, msgtype, _, _ in msgs} == {
        ("/damper/torque", "geometry_msgs/msg/WrenchStamped"), ("/engine_torque_cmd", "std_msgs/msg/Float64")}

    mcap_file = next(folder.glob("*.mcap"))
    with open(mcap_file, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert reader.get_header().profile == "ros2"
        assert summary.statistics.message_count == 3030 and len(summary.chunk_indexes) == 3
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            qos = yaml.safe_load(channel.metadata["offered_qos_profiles"])
            assert qos[0]["reliability"] == "reliable" and qos[0]["history"] == "keep_last"
        ordered = [m.log_time for _, _, m in reader.iter_messages(log_time_order=True)]
        assert ordered == sorted(ordered) and len(ordered) == 3030
        publish = [m.publish_time - m.log_time for _, c, m in reader.iter_messages(topics=["/engine_torque_cmd"])]
        assert publish == [-5] * 30
        assert [m.name for m in reader.iter_metadata()] == ["clutch_damper_ros"]


def test_metadata_yaml_is_rosbag2_version_9(tmp_path):
    folder = tmp_path / "bag"
    _write(folder, seconds=1)
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["message_count"] == 1010 and info["duration"]["nanoseconds"] == 999_000_000
    assert info["starting_time"]["nanoseconds_since_epoch"] == T0
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert counts == {"/damper/torque": 1000, "/engine_torque_cmd": 10}
    assert info["relative_file_paths"] == ["bag_0.mcap"]
    assert "Count: 1000" in bag_info(folder) and "Duration:          0.999000000s" in bag_info(folder)


def test_rotation_by_size_and_by_duration_splits_files_and_loses_nothing(tmp_path):
    by_size, by_time = tmp_path / "size", tmp_path / "time"
    _write(by_size, seconds=6, max_bag_size=65536)
    _write(by_time, seconds=6, max_bag_duration_s=2.0)
    for folder, expected_files in ((by_size, None), (by_time, 3)):
        info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        files = info["relative_file_paths"]
        assert len(files) >= 2 and (expected_files is None or len(files) == expected_files)
        assert sum(f["message_count"] for f in info["files"]) == 6060
        msgs = _rosbags_messages(folder)
        assert len(msgs) == 6060 and sum(1 for _ in read_bag(folder)) == 6060
    sizes = [p.stat().st_size for p in sorted(by_size.glob("*.mcap"))]
    assert max(sizes[:-1]) < 65536 * 2


@pytest.mark.parametrize("cut", ["in_summary", "in_last_chunk", "in_message_index", "after_first_chunk"])
def test_a_file_cut_short_is_repaired_in_place_keeping_every_complete_chunk(tmp_path, cut):
    folder = tmp_path / "bag"
    _write(folder)
    path = next(folder.glob("*.mcap"))
    whole = scan_file(path)
    chunks = whole.summary.chunk_indexes
    first_index = min(chunks[0].message_index_offsets.values())
    at = {"in_summary": path.stat().st_size - 10,
          "in_last_chunk": chunks[2].chunk_start_offset + 100,
          "in_message_index": first_index + 50,
          "after_first_chunk": chunks[1].chunk_start_offset}[cut]
    kept = {"in_summary": 3030, "in_last_chunk": 2020, "in_message_index": 1010, "after_first_chunk": 1010}[cut]
    os.truncate(path, at)
    (folder / "metadata.yaml").unlink()  # as after a crash before the first rotation
    with pytest.raises(Exception):
        _rosbags_messages(folder)
    report = repair_bag(folder)
    assert "repaired" in report[0]
    msgs = _rosbags_messages(folder)
    assert len(msgs) == kept == sum(1 for _ in read_bag(folder))
    torques = [m.wrench.torque.z for topic, _, _, m in msgs if topic == "/damper/torque"]
    assert torques == [float(i) for i in range(len(torques))]
    assert repair_bag(folder) == ["bag_0.mcap: already whole"]


def test_an_unwritable_folder_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(BagError, match="cannot create the bag folder"):
        BagWriter(blocker / "bag")
    (tmp_path / "exists").mkdir()
    with pytest.raises(BagError, match="never overwritten"):
        BagWriter(tmp_path / "exists")


def test_a_full_disk_stops_the_bag_and_keeps_what_was_flushed(small_disk):
    mount = small_disk("256k")
    folder = mount / "bag"
    filler = mount / "filler"
    rng = np.random.default_rng(1)  # incompressible payload: fills the disk in a few chunks
    w = BagWriter(folder)
    topic = w.add_topic("/damper/elements", "sensor_msgs/msg/JointState")
    names = [f"element_{i:02d}" for i in range(1, 11)]
    error, written = None, 0
    for second in range(100):
        for i in range(100):
            x = rng.standard_normal(10)
            w.write(topic, T0 + (second * 100 + i) * 10_000_000, cdr.encode_joint_state(0, names, x, x, x))
        try:
            w.flush()
            written += 100
        except BagError as exc:
            error = str(exc)
            break
    assert error is not None and "disk full" in error and "kept" in error and "repair" not in error
    assert written > 0
    with pytest.raises(BagError, match="closed"):
        w.write(topic, T0, cdr.encode_joint_state(0, names, x, x, x))
    # readable as it stands, with the disk still full: the reserve gave the tails their room
    assert sorted(p.name for p in folder.iterdir()) == ["bag_0.mcap", "metadata.yaml"]
    msgs = _rosbags_messages(folder)
    assert len(msgs) >= written and all(np.isfinite(m.position).all() for _, _, _, m in msgs)
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["topics_with_message_count"][0]["message_count"] == len(msgs) == info["message_count"]
    filler.unlink()  # the user makes room, then repairs: a no-op for an MCAP file already whole
    assert repair_bag(folder) == ["bag_0.mcap: already whole"]


def _fill(mount: Path) -> None:
    """Take every free byte of the small disk."""
    with open(mount / "fill", "wb", buffering=0) as f:
        for size in (65536, 4096, 512, 1):
            try:
                while True:
                    f.write(bytes(size))
            except OSError:
                pass


def test_a_disk_full_from_the_start_gets_a_clear_error_and_leaves_no_folder(small_disk):
    mount = small_disk("256k")
    _fill(mount)
    with pytest.raises(BagError, match="no room to start a bag: disk full"):
        BagWriter(mount / "bag")
    assert not (mount / "bag").exists()


def test_a_chunk_ends_by_log_time_and_by_size_without_a_flush(tmp_path):
    """What a crash leaves of a run faster than the wall clock: the file as it stands, never
    flushed by the caller, repaired."""
    enc = cdr.WrenchStampedEncoder("damper")
    for name, kwargs, most_lost_s in (("by_time", {"chunk_duration_s": 0.25}, 0.25),
                                      ("by_size", {"chunk_duration_s": 1.0, "chunk_size_bytes": 8192}, 0.1)):
        folder = tmp_path / name
        w = BagWriter(folder, **kwargs)
        torque = w.add_topic("/damper/torque", "geometry_msgs/msg/WrenchStamped")
        for i in range(5000):  # 5 s of log time at 1 kHz
            w.write(torque, T0 + i * 1_000_000, enc.encode(i * 1_000_000, float(i)))
        crashed = tmp_path / f"{name}_crashed"
        crashed.mkdir()
        (crashed / "bag_0.mcap").write_bytes((folder / f"{name}_0.mcap").read_bytes())  # no tail: as SIGKILL left it
        repair_bag(crashed)
        kept = [t for _, _, t, _ in _rosbags_messages(crashed)]
        assert kept == [T0 + i * 1_000_000 for i in range(len(kept))]
        assert (T0 + 4_999_000_000 - kept[-1]) * 1e-9 <= most_lost_s, (name, len(kept))
        w.close()


def test_a_repair_without_room_leaves_the_file_as_it_was(small_disk):
    mount = small_disk("512k")
    folder = mount / "bag"
    enc = cdr.WrenchStampedEncoder("damper")
    w = BagWriter(folder, chunk_duration_s=0.1)
    torque = w.add_topic("/damper/torque", "geometry_msgs/msg/WrenchStamped")
    for i in range(2000):
        w.write(torque, T0 + i * 1_000_000, enc.encode(i * 1_000_000, float(i)))
    path = folder / "bag_0.mcap"
    os.truncate(path, path.stat().st_size - 100)  # torn, as a crash leaves it
    (folder / ".reserve").unlink()  # the killed recorder's room: fill it all, and the disk besides
    _fill(mount)
    size = path.stat().st_size
    with pytest.raises(BagError, match="make room and repair again"):
        repair_bag(folder)
    # the file either kept as it was (no room for its summary) or made whole (room for that, not for
    # metadata.yaml): never grown by a torn summary
    assert path.stat().st_size <= size or scan_file(path).complete
    (mount / "fill").unlink()
    assert "repaired" in repair_bag(folder)[0]
    kept = [t for _, _, t, _ in _rosbags_messages(folder)]
    assert len(kept) >= 1800 and kept == [T0 + i * 1_000_000 for i in range(len(kept))]
