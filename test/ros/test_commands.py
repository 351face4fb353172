"""The input gate without ROS: what is refused, clamped, dropped and ramped, and counted."""

from __future__ import annotations

import math

import pytest

from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.ros.commands import CommandGate


@pytest.fixture
def gate():
    p = load_parameters()
    return CommandGate(max_engine_torque_nm=400.0, max_resistance_torque_nm=5000.0, timeout_s=0.5,
                       stale_policy="zero", gear_ratio=p.overall_ratio, max_rate_hz=100.0)


def test_non_finite_is_refused_and_the_last_value_kept(gate):
    assert gate.engine_torque(80.0, 0.0) is None
    for bad in (math.nan, math.inf, -math.inf):
        assert "non-finite" in gate.engine_torque(bad, 0.1)
    assert gate.snapshot(0.2)[0] == 80.0
    assert gate.rejected["engine_torque_cmd: non-finite"] == 3


def test_absurd_magnitudes_are_clamped(gate):
    assert "clamped" in gate.engine_torque(1e9, 0.0)
    assert gate.snapshot(0.0)[0] == 400.0
    gate.resistance_torque(-1e7, 0.0)
    assert gate.snapshot(0.0)[1] == -5000.0


def test_unknown_gear_is_refused(gate):
    assert gate.gear_command(4, 0.0) is None
    assert "unknown gear 17" in gate.gear_command(17, 0.1)
    assert gate.snapshot(0.2)[2] == 4


def test_a_flood_is_thinned_evenly_to_the_rate_limit(gate):
    accepted = [i for i in range(1000) if gate.engine_torque(0.1 * i, i * 1e-4) != "flood"]  # 10 kHz for 0.1 s
    # a burst of 0.05 s worth (5), then one every 10 ms: 14 of 1000 (the 0.1 s holds 9.99 more)
    assert 14 <= len(accepted) <= 15 and accepted[:5] == [0, 1, 2, 3, 4]
    assert gate.rejected["engine_torque_cmd: flood (> 100 Hz)"] == 1000 - len(accepted)
    assert max(b - a for a, b in zip(accepted[5:], accepted[6:])) <= 101  # no gap longer than 1 / 100 Hz
    assert gate.snapshot(0.1)[0] >= 0.1 * 899  # the applied value is the flood's latest but for 10 ms
    assert gate.engine_torque(7.0, 0.2) is None  # after the flood, the next message passes


def test_stale_commands_ramp_to_zero_or_hold(gate):
    gate.engine_torque(100.0, 0.0)
    assert gate.snapshot(0.4)[0] == 100.0
    assert gate.snapshot(0.75)[0] == pytest.approx(50.0)
    assert gate.snapshot(2.0)[0] == 0.0
    assert gate.stale(0.75) == ["engine_torque_cmd"]
    gate.stale_policy = "hold"
    assert gate.snapshot(2.0)[0] == 100.0


def test_a_clutch_engagement_outside_zero_to_one_is_refused_and_the_last_kept(gate):
    assert gate.clutch_command(0.4, 0.0) is None and gate.snapshot(0.0)[3] == 0.4
    for value in (math.nan, -0.1, 1.5, math.inf):
        assert "refused" in gate.clutch_command(value, 0.0)
    assert gate.snapshot(100.0)[3] == 0.4  # held however old: a clutch never ramps to 0
    assert gate.rejected["clutch_cmd: non-finite"] == 2 and gate.rejected["clutch_cmd: outside [0, 1]"] == 2
    assert gate.combined(["engine_torque_cmd", "clutch"], [10.0, 0.7], 0.0) == [] and gate.snapshot(0.0)[3] == 0.7
    assert gate.combined(["engine_torque_cmd", "clutch_cmd"], [10.0, 1.2], 0.0)[0].endswith("refused")
    assert gate.snapshot(0.0)[3] == 0.7
    # a pedal: the same range, and stale as a torque is (policy zero: to 0 over another timeout)
    assert gate.snapshot(0.0)[4] is None and "refused" in gate.pedal_command(1.5, 0.0)
    assert gate.pedal_command(0.6, 0.0) is None and gate.snapshot(0.0)[4] == 0.6
    assert gate.snapshot(gate.timeout_s * 1.5)[4] == pytest.approx(0.3)


def test_a_combined_command_is_applied_whole_or_refused_whole(gate):
    assert gate.combined(["engine_torque_cmd", "gear_cmd"], [60.0, 4.0], 0.0) == []
    assert gate.snapshot(0.0) == (60.0, 0.0, 4, None, None)  # no clutch, no pedal commanded
    for names, values, reason in ((["engine_torque_cmd", "gear_cmd"], [70.0, 9.0], "unknown gear"),
                                  (["engine_torque_cmd", "gear_cmd"], [70.0, 3.5], "gear not a whole number"),
                                  (["engine_torque_cmd", "resistance_torque_cmd"], [70.0, math.nan], "non-finite"),
                                  (["gear_cmd"], [3.0], "malformed"), (["engine_torque_cmd", "brake"], [1.0, 2.0], "malformed"),
                                  (["engine_torque_cmd"], [1.0, 2.0], "malformed")):
        notes = gate.combined(names, values, 0.1)
        assert len(notes) == 1 and notes[0].endswith("refused"), notes
        assert gate.rejected[f"powertrain_cmd: {reason}"] >= 1
        assert gate.snapshot(0.1) == (60.0, 0.0, 4, None, None)  # nothing of it applied
    assert "clamped" in gate.combined(["engine_torque_cmd"], [1e6], 0.2)[0]  # clamped, not refused
    assert gate.snapshot(0.2)[0] == 400.0


def test_the_lockstep_queue_keeps_order_and_its_bound():
    from clutch_damper_ros.ros.commands import LockstepQueue, Release

    queue = LockstepQueue(capacity=2)
    assert queue.take(0.0) is None  # nothing: no period released
    assert queue.put(Release(1.0, 0.0, None, None)) and queue.put(Release(2.0, 0.0, 3, 5))
    assert not queue.put(Release(3.0, 0.0, None, None))  # full: refused, not silently grown
    assert [queue.take(0.0).engine_torque_nm, queue.take(0.0).engine_torque_nm] == [1.0, 2.0]
    assert queue.take(0.0) is None
