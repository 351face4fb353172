"""The embedded schemas are what an independent generator (rosbags) makes of the Jazzy types."""

from __future__ import annotations

import pytest
from rosbags.typesys import Stores, get_typestore

from clutch_damper_ros.recording.schemas import DEFINITIONS, TYPE_HASHES

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


@pytest.mark.parametrize("msgtype", sorted(DEFINITIONS))
def test_definition_and_type_hash_match_rosbags(msgtype):
    definition, _ = TYPESTORE.generate_msgdef(msgtype, ros_version=2)
    assert DEFINITIONS[msgtype] == definition
    assert TYPE_HASHES[msgtype] == TYPESTORE.hash_rihs01(msgtype)


def test_every_recorded_topic_has_a_schema():
    from clutch_damper_ros.recording.recorder import ALL_TOPICS

    assert {msgtype for _, _, msgtype in ALL_TOPICS} <= set(DEFINITIONS)
