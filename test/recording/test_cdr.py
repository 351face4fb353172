"""The CDR encoders against two independent implementations: rclpy's and rosbags'."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from clutch_damper_ros.recording import cdr

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
NAMES = [f"element_{i:02d}" for i in range(1, 11)]


def _rosbags(data: bytes, msgtype: str):
    return TYPESTORE.deserialize_cdr(data, msgtype)


def test_wrench_stamped_decodes_in_rosbags_with_stamp_frame_and_torque():
    data = cdr.WrenchStampedEncoder("damper").encode(3_000_250_000, 1.5)
    msg = _rosbags(data, "geometry_msgs/msg/WrenchStamped")
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (3, 250_000, "damper")
    assert msg.wrench.torque.z == 1.5 and msg.wrench.force.x == 0.0
    assert cdr.decode_wrench_stamped(data)[3][2] == 1.5


def test_joint_state_template_is_patched_in_place_and_decodes_each_time():
    enc = cdr.JointStateEncoder(NAMES, "damper")
    x = np.linspace(-1e-3, 1e-3, 10)
    first = enc.encode(1_000_000_000, x, 2 * x, -x)
    second = enc.encode(2_000_000_000, 3 * x, x, x)
    msg = _rosbags(first, "sensor_msgs/msg/JointState")
    assert list(msg.name) == NAMES and np.array_equal(msg.position, x) and np.array_equal(msg.effort, -x)
    t, frame, names, p, v, e = cdr.decode_joint_state(second)
    assert t == 2_000_000_000 and frame == "damper" and names == NAMES
    assert np.array_equal(p, 3 * x) and np.array_equal(v, x)
    assert first == cdr.encode_joint_state(1_000_000_000, NAMES, x, 2 * x, -x, "damper")


def test_variable_messages_decode_in_rosbags():
    assert _rosbags(cdr.encode_float64(-2.5), "std_msgs/msg/Float64").data == -2.5
    assert _rosbags(cdr.encode_int32(-1), "std_msgs/msg/Int32").data == -1
    assert _rosbags(cdr.encode_string("parameters\nä"), "std_msgs/msg/String").data == "parameters\nä"
    assert _rosbags(cdr.ClockEncoder().encode(5_000_000_007), "rosgraph_msgs/msg/Clock").clock.nanosec == 7
    status = cdr.Status(1, "engine_torque_cmd", "non-finite", "hw", (("value", "nan"), ("k", "")))
    msg = _rosbags(cdr.encode_diagnostic_array(9_000_000_000, [status, status]), "diagnostic_msgs/msg/DiagnosticArray")
    assert len(msg.status) == 2 and msg.status[1].level == 1 and msg.status[1].values[0].value == "nan"
    assert cdr.decode_diagnostic_status(cdr.encode_diagnostic_status(status)) == status


def test_bytes_match_what_rclpy_serialises_field_for_field():
    serialization = pytest.importorskip("rclpy.serialization")
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState

    x = np.arange(10.0)
    js = serialization.deserialize_message(cdr.JointStateEncoder(NAMES, "damper").encode(7, x, x, x), JointState)
    assert list(js.name) == NAMES and list(js.velocity) == list(x) and js.header.stamp.nanosec == 7
    assert len(serialization.serialize_message(js)) == len(cdr.encode_joint_state(7, NAMES, x, x, x, "damper"))
    w = serialization.deserialize_message(cdr.WrenchStampedEncoder("damper").encode(1, 4.0), WrenchStamped)
    assert w.wrench.torque.z == 4.0 and len(serialization.serialize_message(w)) == 76
    d = serialization.deserialize_message(
        cdr.encode_diagnostic_array(0, [cdr.Status(2, "n", "m", "h", (("a", "b"),))]), DiagnosticArray)
    assert d.status[0].level == b"\x02" and d.status[0].values[0].key == "a"


def test_joint_states_with_empty_sequences_have_no_padding_and_rclpy_reads_them():
    # powertrain_cmd carries positions only; Fast-CDR pads no empty sequence (a 92-byte message
    # from rclpy once failed to decode here when the reader padded)
    serialization = pytest.importorskip("rclpy.serialization")
    from sensor_msgs.msg import JointState

    names = ["engine_torque_cmd", "gear_cmd"]
    data = cdr.encode_joint_state(30_000_000, names, [80.0, 3.0])
    assert len(data) == 92
    msg = serialization.deserialize_message(data, JointState)
    assert (msg.header.stamp.nanosec, list(msg.name), list(msg.position), len(msg.velocity), len(msg.effort)) == \
        (30_000_000, names, [80.0, 3.0], 0, 0)
    stamp, _, decoded_names, position, velocity, effort = cdr.decode_joint_state(data)
    assert (stamp, decoded_names, list(position), velocity.size, effort.size) == (30_000_000, names, [80.0, 3.0], 0, 0)
