"""Streamed runs: the Parquet table equals the in-memory result, memory stays flat on long runs,
and a full disk keeps what was written."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest

from clutch_damper_ros.analyses.run import simulate_streamed
from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.inputs.scenarios import from_profile, tip_in_tip_out
from clutch_damper_ros.recording.table import TableError, TableWriter, read_table

ROAD = ["road.rolling_resistance_coefficient=0.012", "road.drag_area_m2=0.65"]


def test_the_streamed_table_equals_the_in_memory_run(tmp_path, params):
    scenario = tip_in_tip_out(params)
    in_memory = run_scenario(params, scenario, record_interval_s=1e-3)
    summary, series, _ = simulate_streamed(params, scenario, tmp_path, 1e-3, chunk_s=0.1)  # 0.7 s: 7 parts
    assert len(list((tmp_path / "run.parquet").glob("part-*.parquet"))) == 7
    table = read_table(tmp_path / "run.parquet")
    for name in ("time_s", "angles_rad", "speeds_rad_per_s", "element_displacement_m", "element_normal_force_n",
                 "element_friction_force_n", "damper_torque_pump_side_nm", "engine_torque_nm", "overall_ratio"):
        assert np.array_equal(getattr(table, name), getattr(in_memory, name)), name
    for name in in_memory.ledger:
        assert np.array_equal(table.ledger[name], in_memory.ledger[name]), name
    assert summary["peak_damper_torque_nm"] == in_memory.stats["peak_damper_torque_nm"]
    assert summary["rows_written"] == in_memory.time_s.size
    # an independent reader sees one table with its units in the column names
    independent = pq.read_table(tmp_path / "run.parquet")
    assert independent.num_rows == in_memory.time_s.size
    assert "element_10_normal_force_n" in independent.column_names and "engine_speed_rad_per_s" in independent.column_names
    # short run: the figures get every row
    assert series.time_s.size == in_memory.time_s.size


def test_the_figures_of_a_long_run_keep_every_peak(tmp_path):
    p = load_parameters(overrides=ROAD)
    scenario = from_profile(p, "drive_cycle_3rd", duration_s=120.0)
    summary, series, snapshots = simulate_streamed(p, scenario, tmp_path, 1e-3)
    full = read_table(tmp_path / "run.parquet")
    assert series.time_s.size <= 2 * 2000 + 200  # a min/max pair per bin, whatever the length
    for name in ("damper_torque_pump_side_nm", "engine_torque_nm"):
        assert getattr(series, name).max() == getattr(full, name).max()
        assert getattr(series, name).min() == getattr(full, name).min()
    assert np.array_equal(series.speeds_rad_per_s.max(axis=0), full.speeds_rad_per_s.max(axis=0))
    peak = next(s for s in snapshots if s.label == "at the peak torque")
    row = int(np.argmax(full.damper_torque_pump_side_nm))
    assert peak.time_s == full.time_s[row] and np.array_equal(peak.element_displacement_m, full.element_displacement_m[row])
    assert summary["peak_damper_torque_nm"] >= full.damper_torque_pump_side_nm.max()


def _peak_memory_mb(out, duration: float) -> tuple[float, dict]:
    command = [sys.executable, "-m", "clutch_damper_ros.cli", "simulate", "--profile", "drive_cycle_3rd",
               "--duration", str(duration), "--out", str(out)] + [a for kv in ROAD for a in ("--set", kv)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(process.pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0, process.stderr.read().decode()
    return usage.ru_maxrss / 1024.0, json.loads((out / "summary.json").read_text())


def test_memory_stays_flat_however_long_the_run(tmp_path):
    """A run six times as long must not need more memory: in memory, the 100 s between them
    would hold about 75 MB of rows (1000 rows of 77 float64 per simulated second)."""
    short_mb, short = _peak_memory_mb(tmp_path / "short", 20.0)
    long_mb, long = _peak_memory_mb(tmp_path / "long", 120.0)
    assert long["rows_written"] == 120001 and short["rows_written"] == 20001
    assert long_mb < short_mb + 25.0, (short_mb, long_mb)


def test_a_full_disk_stops_the_table_with_a_clear_error_and_keeps_the_parts(small_disk, params):
    disk = small_disk("3M")
    run = run_scenario(params, tip_in_tip_out(params), record_interval_s=2.5e-4)  # 2801 rows, ~1 MB a part
    writer = TableWriter(disk / "run.parquet", run, "tip_in_tip_out")
    with pytest.raises(TableError, match=r"writing stopped after \d+ rows in \d+ parts, which stay readable"):
        for _ in range(20):
            writer.write(run)
    assert writer.parts >= 1
    kept = read_table(disk / "run.parquet")
    assert kept.time_s.size == writer.rows
    assert not list((disk / "run.parquet").glob("*.partial"))
    with pytest.raises(TableError, match="already exists"):
        TableWriter(disk / "run.parquet", run, "again")
    # a rerun replaces its own table, and nothing else
    (disk / "filler").unlink()
    assert TableWriter(disk / "run.parquet", run, "again", replace=True).parts == 0
    assert not (disk / "run.parquet").exists() or not list((disk / "run.parquet").iterdir())
    (disk / "run.parquet" / "notes.txt").write_text("mine")
    with pytest.raises(TableError, match="is not a table of parts"):
        TableWriter(disk / "run.parquet", run, "again", replace=True)
