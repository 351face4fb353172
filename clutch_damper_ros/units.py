"""Unit conversions, in one place: the model stores SI (rad/s, m/s); commands and figures may
show rpm and km/h.  Imports nothing from the project (every layer may use it)."""

from __future__ import annotations

import math

RPM_PER_RAD_PER_S = 30.0 / math.pi
KMH_PER_M_PER_S = 3.6


def rpm_to_rad_per_s(rpm: float) -> float:
    return rpm * math.pi / 30.0  # the order of operations the results were made with, to the last bit


def rad_per_s_to_rpm(w: float) -> float:
    return w * 30.0 / math.pi


def kmh_to_m_per_s(kmh: float) -> float:
    return kmh / KMH_PER_M_PER_S


def m_per_s_to_kmh(v: float) -> float:
    return v * KMH_PER_M_PER_S
