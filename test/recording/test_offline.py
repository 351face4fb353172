"""`simulate --record`: the paper run, tick by tick, in a bag; read back, compared, re-simulated."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.inputs import paper_step
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.recording.bag import read_run_metadata
from clutch_damper_ros.recording.offline import record_scenario
from clutch_damper_ros.recording.recorder import ALL_TOPICS
from clutch_damper_ros.recording.replay import resimulate

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope="module")
def paper_bag(tmp_path_factory):
    params = load_parameters().with_overrides({"scenario": "paper_step"})
    folder = tmp_path_factory.mktemp("offline") / "bag"
    record_scenario(params, folder)
    return params, folder


def test_the_bag_has_every_topic_of_the_node_with_its_type(paper_bag):
    _, folder = paper_bag
    with AnyReader([folder], default_typestore=TYPESTORE) as reader:
        topics = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
    assert {name: msgtype for _, name, msgtype in ALL_TOPICS} == {t: m for t, (m, _) in topics.items()}
    for name in ("/damper/torque", "/damper/torque_turbine_side", "/damper/elements", "/powertrain/joint_states",
                 "/clock"):
        assert topics[name][1] == 600  # 0.6 s at 1 kHz
    assert topics["/clutch_damper/applied_inputs"][1] == 2  # 0 N*m, then the step to 100 N*m


def test_recorded_outputs_are_the_model_run_offline_at_every_tick(paper_bag):
    params, folder = paper_bag
    result = run_scenario(params, paper_step(params))  # every step; the ticks are every 4th
    with AnyReader([folder], default_typestore=TYPESTORE) as reader:
        torque = [(reader.deserialize(raw, c.msgtype)) for c, _, raw in reader.messages(
            connections=[c for c in reader.connections if c.topic == "/damper/torque"])]
        states = [(reader.deserialize(raw, c.msgtype)) for c, _, raw in reader.messages(
            connections=[c for c in reader.connections if c.topic == "/powertrain/joint_states"])]
        elements = [(reader.deserialize(raw, c.msgtype)) for c, _, raw in reader.messages(
            connections=[c for c in reader.connections if c.topic == "/damper/elements"])]
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in torque])
    rows = np.rint(stamps / result.time_step_s).astype(int)
    assert np.allclose(result.time_s[rows], stamps, atol=1e-12, rtol=0)
    bag_torque = np.array([m.wrench.torque.z for m in torque])
    np.testing.assert_allclose(bag_torque, result.damper_torque_pump_side_nm[rows], rtol=0, atol=1e-9)
    assert list(states[0].name)[6:] == ["clutch"] and all(m.velocity[6] == 0.0 for m in states)  # locked throughout
    np.testing.assert_allclose(np.array([m.velocity[:6] for m in states]), result.speeds_rad_per_s[rows], rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.array([m.position for m in elements]), result.element_displacement_m[rows],
                               rtol=0, atol=1e-12)
    assert abs(bag_torque.max() - 145.0) < 0.5  # the paper's overshoot, sampled at 1 kHz
    assert [m.effort[0] for m in states][40] == 0.0 and [m.effort[0] for m in states][60] == 100.0


def test_parameters_and_version_are_in_the_bag_and_resimulation_is_identical(paper_bag):
    params, folder = paper_bag
    run = read_run_metadata(folder)
    assert run["version"] and "drive_shafts:" in run["parameters"] and "damping_nms_per_rad: 91.4663" in run["parameters"]
    again = resimulate(folder)
    assert again.ticks == 600 and again.identical, again.report()
    assert all(c.compared == 600 and c.max_deviation == 0.0 for c in again.topics.values())


def test_resimulation_reports_a_recorded_value_that_the_model_does_not_reproduce(paper_bag, tmp_path):
    from clutch_damper_ros.recording import cdr
    from clutch_damper_ros.recording.bag import BagWriter, read_bag, read_metadata

    _, folder = paper_bag
    run = read_run_metadata(folder)
    topics = read_metadata(folder)["topics_with_message_count"]
    altered = tmp_path / "altered"
    with BagWriter(altered, metadata={"clutch_damper_ros": run}) as w:
        handles = {t["topic_metadata"]["name"]: w.add_topic(t["topic_metadata"]["name"], t["topic_metadata"]["type"])
                   for t in topics}
        seen = 0
        for m in read_bag(folder):
            data = m.data
            if m.topic == "/damper/torque":
                seen += 1
                if seen == 300:
                    t, _, _, torque = cdr.decode_wrench_stamped(data)
                    data = cdr.WrenchStampedEncoder("damper").encode(t, torque[2] + 0.25)
            w.write(handles[m.topic], m.log_time_ns, data, m.publish_time_ns)
    again = resimulate(altered)
    assert not again.identical
    assert again.topics["torque"].identical_bytes == 599
    assert again.topics["torque"].max_deviation == pytest.approx(0.25, abs=1e-9)
    assert again.topics["elements"].identical_bytes == 600


def test_a_profile_run_carries_its_profile_and_resimulates_from_elsewhere_after_the_file_is_gone(tmp_path, monkeypatch):
    """Issue 21: profile.path is recorded as given; relative, it meant the recording's working
    directory.  The bag carries the profile's text and SHA-256, and re-simulates from another
    directory after the file was deleted."""
    import hashlib
    import os

    from clutch_damper_ros.inputs.profiles import packaged_profiles_dir

    here = tmp_path / "bench_pc"
    here.mkdir()
    text = (packaged_profiles_dir() / "paper_tip_in.csv").read_text(encoding="utf-8")
    (here / "my_tip_in.csv").write_text(text, encoding="utf-8")
    monkeypatch.chdir(here)
    params = load_parameters().with_overrides({"scenario": "profile", "profile.path": "my_tip_in.csv"})
    record_scenario(params, here / "bag")
    run = read_run_metadata(here / "bag")
    assert run["profile_name"] == "my_tip_in.csv" and run["profile_text"] == text
    assert run["profile_sha256"] == hashlib.sha256(text.encode()).hexdigest()
    os.remove(here / "my_tip_in.csv")
    elsewhere = tmp_path / "laptop"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    again = resimulate(here / "bag")
    assert again.identical and again.ticks > 0, again.report()
    assert "my_tip_in.csv" in again.report()


def test_simulate_record_on_a_full_disk_says_so_exits_3_and_leaves_a_readable_bag(small_disk):
    import subprocess
    import sys

    mount = small_disk("1m")
    done = subprocess.run([sys.executable, "-m", "clutch_damper_ros.cli", "simulate", "--duration", "5",
                           "--record-interval", "0.1", "--record", "--out", str(mount / "run")],
                          capture_output=True, text=True)
    assert done.returncode == 3, done.stderr
    assert "--record:" in done.stderr and "recording stopped: disk full" in done.stderr and "Traceback" not in done.stderr
    assert "of the run's 5 s" in done.stderr
    folder = mount / "run" / "bag"
    assert sorted(p.name for p in folder.iterdir()) == ["bag_0.mcap", "metadata.yaml"]
    with AnyReader([folder], default_typestore=TYPESTORE) as reader:  # no repair needed
        conns = [c for c in reader.connections if c.topic == "/damper/torque"]
        stamps = [reader.deserialize(raw, c.msgtype).header.stamp for c, _, raw in reader.messages(connections=conns)]
    ticks = [s.sec * 1000 + s.nanosec // 1_000_000 for s in stamps]
    assert 100 < len(ticks) < 5000 and ticks == list(range(1, len(ticks) + 1))  # from the start, no gap, cut short


def test_simulate_whose_table_meets_a_full_disk_exits_3_naming_what_was_kept(small_disk):
    import subprocess
    import sys

    mount = small_disk("256k")
    done = subprocess.run([sys.executable, "-m", "clutch_damper_ros.cli", "simulate", "--duration", "20",
                           "--out", str(mount / "run")], capture_output=True, text=True)
    assert done.returncode == 3, done.stderr
    assert "writing stopped after" in done.stderr and "stay readable" in done.stderr and "Traceback" not in done.stderr


def test_a_dual_mass_flywheel_run_is_recorded_and_resimulates_bit_for_bit(tmp_path):
    """config/dmf.yaml (doc/dmf.md): both chains' coils on /damper/elements (the outer spring's 36,
    then the inner spring's 30), the stage list's own bodies on the joint states; the bag carries
    the file and re-simulates bit for bit."""
    from clutch_damper_ros.model.parameters import DEFAULT_CONFIG

    params = load_parameters(DEFAULT_CONFIG.parent / "dmf.yaml").with_overrides({"scenario": "paper_step"})
    folder = tmp_path / "bag"
    record_scenario(params, folder)
    assert "secondary_flywheel:" in read_run_metadata(folder)["parameters"]
    with AnyReader([folder], default_typestore=TYPESTORE) as reader:
        connection = next(c for c in reader.connections if c.topic == "/damper/elements")
        first = reader.deserialize(next(reader.messages(connections=[connection]))[2], connection.msgtype)
    assert list(first.name) == [f"element_{i:02d}" for i in range(1, 37)] + [f"inner_{j:02d}" for j in range(1, 31)]
    assert len(first.position) == 66 and np.all(np.isfinite(first.effort))
    again = resimulate(folder)
    assert again.ticks == 600 and again.identical, again.report()


def test_a_dual_mass_flywheel_launch_slips_on_the_bag_and_resimulates_bit_for_bit(tmp_path):
    """The DMF's clutch after the damper (model/block_clutch.py): the disc is a joint of its own
    after the default's six, the clutch after it; the slip and the lock re-simulate exactly."""
    from clutch_damper_ros.model.parameters import DEFAULT_CONFIG

    # as `simulate --scenario launch --record` names it, so that the re-simulation starts there
    params = load_parameters(DEFAULT_CONFIG.parent / "dmf.yaml").with_overrides(
        {"scenario": "launch", "launch.duration_s": 1.0})
    folder = tmp_path / "bag"
    record_scenario(params, folder)
    with AnyReader([folder], default_typestore=TYPESTORE) as reader:
        connection = next(c for c in reader.connections if c.topic == "/powertrain/joint_states")
        states = [reader.deserialize(raw, connection.msgtype) for _, _, raw in reader.messages(connections=[connection])]
    assert list(states[0].name) == ["engine", "turbine", "gearbox", "wheel_left", "wheel_right", "vehicle", "disc",
                                    "clutch"]
    slip = np.array([s.velocity[7] for s in states])
    secondary_less_disc = np.array([s.velocity[1] - s.velocity[6] for s in states])
    assert slip.max() > 50.0 and slip[-1] == 0.0  # slipping from idle, locked by 1 s
    assert np.array_equal(slip, secondary_less_disc)
    again = resimulate(folder)
    assert again.ticks == 1000 and again.identical, again.report()
