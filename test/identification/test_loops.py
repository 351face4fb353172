"""Measured loop files: units, the bench motion they imply, and every kind of bad file refused
with its file, line and column."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clutch_damper_ros.identification.loops import LoopError, loop_scenario, read_loop, read_loops, write_loop
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.inputs.scenarios import Bench, Scenario, bench_hysteresis

GOOD_HEADER = "time [ms],Engine speed [rad/s],windup [deg],damper_torque [N·m]\n"


def _sine_rows(cycles: float = 2.0, n: int = 400) -> str:
    rows = []
    for i in range(n):
        t = i / (n - 1) * cycles / 2.0  # 2 Hz
        rows.append(f"{t * 1e3:.6f},209.44,{8.594 - 8.594 * math.cos(4 * math.pi * t):.9f},{10 * math.sin(4 * math.pi * t):.6f}")
    return "\n".join(rows) + "\n"


def test_units_are_converted_and_the_stroke_becomes_a_series(tmp_path):
    path = tmp_path / "loop.csv"
    path.write_text("# a bench run\n" + GOOD_HEADER + _sine_rows())
    loop = read_loop(path)
    assert loop.frequency_hz == pytest.approx(2.0, rel=1e-6)
    assert loop.engine_speed_rpm == pytest.approx(2000.0, rel=1e-4)
    assert loop.time_s[-1] == pytest.approx(1.0)
    assert loop.windup_rad.max() == pytest.approx(math.radians(2 * 8.594), rel=1e-4)  # the samples miss the crest a little
    assert loop.windup_fit_error_rad < 1e-8
    assert loop.harmonics[0, 0] == pytest.approx(-math.radians(8.594), rel=1e-6)  # -A cos(w t)
    assert np.abs(loop.harmonics[1:]).max() < 1e-8
    assert read_loops(tmp_path)[0].path == str(path)


def test_the_bench_driven_by_a_series_is_the_sinusoidal_bench(params):
    """Frictionless (a smooth response): amplitude 0 plus a first harmonic -A is the sinusoid."""
    p = params.with_overrides({"friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0})
    sine = bench_hysteresis(p)
    b = sine.bench
    series = Scenario("bench_hysteresis", sine.duration_s, bench=Bench(b.speed_rad_per_s, 0.0, b.mean_windup_rad,
                                                                        b.frequency_hz, b.cycles, ((-b.amplitude_rad, 0.0),)))
    one, two = run_scenario(p, sine), run_scenario(p, series)
    assert np.abs(one.windup_rad - two.windup_rad).max() < 1e-12
    assert np.abs(one.damper_torque_pump_side_nm - two.damper_torque_pump_side_nm).max() < 1e-8


def test_a_loop_written_and_read_back_drives_the_same_bench(tmp_path, params):
    # fixed steps: the error control's choices would move the torque by up to its tolerance
    p = params.with_overrides({"friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0,
                               "integrator.error_control": False, "integrator.time_step_s": 2.5e-4})
    run = run_scenario(p, bench_hysteresis(p), record_interval_s=1e-3)
    loop = read_loop(write_loop(tmp_path / "l.csv", run.time_s, 2000.0, run.windup_rad, run.damper_torque_pump_side_nm))
    again = run_scenario(p, loop_scenario(loop), record_interval_s=1e-3)
    assert np.abs(again.damper_torque_pump_side_nm - run.damper_torque_pump_side_nm).max() < 1e-4  # the file's 6 decimals


@pytest.mark.parametrize("header, rows, message", [
    ("time,engine speed [rpm],windup [deg],damper torque [N*m]\n", None, "column 1 ('time'): no unit"),
    ("time [s],engine speed [rpm],windup [deg]\n", None, "missing column 'damper torque [unit]'"),
    ("time [s],engine speed [Hz],windup [deg],damper torque [N*m]\n", None,
     "column 'engine speed [Hz]': unknown unit 'Hz'"),
    (GOOD_HEADER, "0.0,209.44,0.0,x\n", "line 2, column 'damper_torque [N·m]': 'x' is not a number"),
    (GOOD_HEADER, "0.0,nan,0.0,1.0\n", "line 2, column 'Engine speed [rad/s]': 'nan' is not a finite number"),
    (GOOD_HEADER, "5.0,209.44,0.0,1.0\n4.0,209.44,0.0,1.0\n", "line 3, column 'time [ms]': the time does not increase"),
    (GOOD_HEADER, "0.0,209.44\n", "line 2, column 'windup [deg]': missing value"),
])
def test_a_bad_loop_file_is_refused_naming_file_line_and_column(tmp_path, header, rows, message):
    path = tmp_path / "bad.csv"
    path.write_text(header + (rows if rows is not None else _sine_rows()))
    with pytest.raises(LoopError) as caught:
        read_loop(path)
    assert str(caught.value).startswith(str(path)) and message in str(caught.value)


def test_a_loop_shorter_than_a_cycle_or_not_periodic_is_refused(tmp_path):
    short = tmp_path / "short.csv"
    short.write_text(GOOD_HEADER + _sine_rows(cycles=0.6, n=100))
    with pytest.raises(LoopError, match="cycles of .* a loop needs at least one"):
        read_loop(short)
    drift = tmp_path / "drift.csv"
    rows = [f"{i:.3f},209.44,{0.01 * i + 5 * math.sin(4 * math.pi * i / 1e3):.6f},1.0" for i in range(2000)]
    drift.write_text(GOOD_HEADER + "\n".join(rows) + "\n")
    with pytest.raises(LoopError, match="not periodic"):
        read_loop(drift)
