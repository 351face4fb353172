"""The unit conversions every layer shares."""

import math

import pytest

from clutch_damper_ros.units import kmh_to_m_per_s, m_per_s_to_kmh, rad_per_s_to_rpm, rpm_to_rad_per_s


def test_conversions_are_the_definitions_and_invert_each_other():
    assert rpm_to_rad_per_s(60.0) == pytest.approx(2.0 * math.pi)  # one revolution per second
    assert kmh_to_m_per_s(36.0) == pytest.approx(10.0)
    for x in (0.0, 1.0, 2354.0, -700.0):
        assert rad_per_s_to_rpm(rpm_to_rad_per_s(x)) == pytest.approx(x)
        assert m_per_s_to_kmh(kmh_to_m_per_s(x)) == pytest.approx(x)
