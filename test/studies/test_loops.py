"""Closed-loop studies: the file's section, the metrics of one run (growth, saturation)."""

from __future__ import annotations

import numpy as np
import pytest

from clutch_damper_ros.control.closed_loop import LoopRun
from clutch_damper_ros.studies.loops import loop_metrics
from clutch_damper_ros.studies.study import StudyError, load_study


def _study(tmp_path, body: str):
    path = tmp_path / "study.yaml"
    path.write_text("study:\n" + body)
    return load_study(path)


def test_a_closed_loop_study_has_a_column_per_controller_profile_and_metric(tmp_path):
    study = _study(tmp_path, "  closed_loop: {controllers: [anti_jerk, designed], profiles: [tip_in, tip_in_shift]}\n"
                             "  axes: {vehicle.mass_kg: [1300.0, 1500.0]}\n")
    assert "designed.tip_in.peak_damper_torque_nm" in study.metrics
    assert "anti_jerk.tip_in_shift.shift_torque_step_nm" in study.metrics
    assert len(study.metrics) == 2 * (6 + 5)
    plain = _study(tmp_path, "  axes: {vehicle.mass_kg: [1300.0, 1500.0]}\n")
    assert {c["case_id"] for c in study.cases}.isdisjoint(c["case_id"] for c in plain.cases)


@pytest.mark.parametrize("section, message", [
    ("{controllers: [pid]}", "controllers"),
    ("{profiles: [drive_cycle]}", "profiles"),
    ("{period_ticks: 0}", "period_ticks"),
    ("{controller: [anti_jerk]}", "unknown key"),
])
def test_a_bad_closed_loop_section_is_refused(tmp_path, section, message):
    with pytest.raises(StudyError, match=message):
        _study(tmp_path, f"  closed_loop: {section}\n  axes: {{vehicle.mass_kg: [1300.0]}}\n")
    with pytest.raises(StudyError, match="no closed-loop metric"):
        _study(tmp_path, "  closed_loop: {}\n  metrics: [max_windup_rad]\n  axes: {vehicle.mass_kg: [1300.0]}\n")


def _run(torque: np.ndarray, engine: np.ndarray) -> LoopRun:
    n = torque.size
    return LoopRun(np.arange(n, dtype=np.int64) * 1_000_000, torque, torque, engine, np.zeros((n, 6)))


def test_a_growing_oscillation_is_unstable_and_saturation_is_the_longest_stretch_at_the_limit():
    t = np.arange(601) * 1e-3
    settled = 100.0 + 0.5 * np.exp(-5.0 * t) * np.sin(2 * np.pi * 5.0 * t)
    growing = 100.0 + 0.5 * np.exp(+5.0 * t) * np.sin(2 * np.pi * 5.0 * t)
    engine = np.full(t.size, 100.0)
    engine[100:130] = 400.0  # 30 ticks at the limit, then 10 more
    engine[200:210] = -400.0
    calm = loop_metrics(_run(settled, engine), "tip_in", 400.0, 0.05, 100.0)
    assert calm["unstable"] == 0.0 and calm["saturated_s"] == pytest.approx(0.030)
    assert loop_metrics(_run(growing, engine), "tip_in", 400.0, 0.05, 100.0)["unstable"] == 1.0
