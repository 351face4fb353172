"""Sweeps on real Dask clusters: a LocalCluster, a scheduler and workers started apart over TCP,
a worker killed mid-study, a study interrupted and resumed, a failing case."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from clutch_damper_ros.studies.study import load_study
from clutch_damper_ros.studies.sweep import JOURNAL, RESULTS, read_journal, run_case, run_study

BIN = Path(sys.executable).parent
SMALL = """study:
  scenario: paper_step
  duration_s: 0.25
  axes:
    arc_spring.rate_n_per_m: {start: 20000, stop: 30000, num: 3}
    friction.static_coefficient: [-0.01, 0.05, 0.09]
  tie:
    friction.kinetic_coefficient: friction.static_coefficient
"""
# about 30 ms a case: long enough to act while it runs
SLOW = """study:
  scenario: paper_step
  duration_s: 2.0
  set:
    arc_spring.elements: 40
  axes:
    arc_spring.rate_n_per_m: {start: 20000, stop: 30000, num: 20}
    friction.static_coefficient: {start: 0.03, stop: 0.12, num: 8}
  tie:
    friction.kinetic_coefficient: friction.static_coefficient
  metrics: [peak_damper_torque_nm, max_windup_rad]
"""


def write(folder: Path, text: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "study.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def metrics_table(out: Path) -> dict:
    """results.parquet without the wall times; NaN as the string 'nan', so that == compares it."""
    table = pq.read_table(str(out / RESULTS)).to_pydict()
    return {k: ["nan" if isinstance(x, float) and x != x else x for x in v] for k, v in table.items()
            if k not in ("wall_time_s", "simulation_time_s")}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def tcp_cluster():
    """`dask scheduler` and two `dask worker` processes, started as a user would, on loopback."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    scheduler = subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                  "--no-dashboard"], env=env,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    workers = [subprocess.Popen([str(BIN / "dask"), "worker", address, "--nthreads", "1", "--nworkers", "1",
                                 "--no-dashboard", "--name", f"w{i}"], env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
               for i in range(2)]
    from dask.distributed import Client

    deadline = time.monotonic() + 60
    with Client(address, timeout="30s") as client:
        while len(client.scheduler_info()["workers"]) < 2:
            assert time.monotonic() < deadline, "the workers did not join"
            time.sleep(0.2)
    yield address, workers
    for process in [*workers, scheduler]:
        try:
            os.killpg(process.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    for process in [*workers, scheduler]:
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)


def test_a_sweep_on_a_local_cluster_gives_each_case_and_records_the_failures(tmp_path):
    study = load_study(write(tmp_path, SMALL))
    summary = run_study(study, tmp_path / "out", workers=2)
    assert summary["workers"] == 2 and summary["run_now"] == 9 and summary["failed_now"] == 3
    table = metrics_table(tmp_path / "out")
    assert table["status"].count("ok") == 6 and table["status"].count("failed") == 3
    for i, status in enumerate(table["status"]):
        if status == "failed":
            assert table["friction.static_coefficient"][i] < 0 and "must be >= 0" in table["reason"][i]
    # each case's metrics are those of the same case run here, in this process
    for i, case in enumerate(study.cases):
        here = run_case(study.spec(), case)
        for metric in ("peak_damper_torque_nm", "max_windup_rad", "settling_time_s"):
            mine = "nan" if np.isnan(here[metric]) else here[metric]
            assert mine == table[metric][i], (metric, i)
    # on the workers, not here: two worker processes took cases
    journal = read_journal(tmp_path / "out")
    assert len({row["worker_pid"] for row in journal.values() if "worker_pid" in row} - {os.getpid()}) >= 1


def test_a_separately_started_scheduler_gives_the_same_table(tmp_path, tcp_cluster):
    address, _ = tcp_cluster
    study = load_study(write(tmp_path, SMALL))
    run_study(study, tmp_path / "local", workers=2)
    summary = run_study(study, tmp_path / "tcp", scheduler=address)
    assert summary["workers"] == 2
    assert metrics_table(tmp_path / "tcp") == metrics_table(tmp_path / "local")


def _wait_for_lines(path: Path, n: int, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not (path.exists() and len(path.read_text().splitlines()) >= n):
        assert time.monotonic() < deadline, f"{path}: fewer than {n} lines after {timeout} s"
        time.sleep(0.02)


def _sweep(study: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "clutch_damper_ros.cli", "sweep", str(study), "--out", str(out),
                             *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _one_line_per_case(out: Path, study) -> None:
    ids = [json.loads(line)["case_id"] for line in (out / JOURNAL).read_text().splitlines() if line.strip()]
    assert sorted(ids) == sorted(c["case_id"] for c in study.cases)  # none lost, none twice


def test_a_worker_killed_mid_study_loses_no_case_and_counts_none_twice(tmp_path, tcp_cluster):
    address, workers = tcp_cluster
    path = write(tmp_path, SLOW)
    study = load_study(path)
    out = tmp_path / "out"
    process = _sweep(path, out, "--scheduler", address)
    _wait_for_lines(out / JOURNAL, 10)
    os.killpg(workers[0].pid, signal.SIGKILL)  # the worker and its nanny: gone for good
    _, err = process.communicate(timeout=300)
    assert process.returncode == 0, err
    assert len((out / JOURNAL).read_text().splitlines()) < len(study.cases) + 1
    _one_line_per_case(out, study)
    assert metrics_table(out)["status"].count("ok") == len(study.cases)


def test_an_interrupted_study_resumes_where_it_stopped(tmp_path):
    path = write(tmp_path, SLOW)
    study = load_study(path)
    out = tmp_path / "out"
    process = _sweep(path, out, "--workers", "2")
    _wait_for_lines(out / JOURNAL, 10)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert "run the same command again to go on" in err
    first = len(read_journal(out))
    assert 10 <= first < len(study.cases)
    # the table of an interrupted study says which cases are still to run
    assert metrics_table(out)["status"].count("pending") == len(study.cases) - first
    again = _sweep(path, out, "--workers", "2")
    _, err = again.communicate(timeout=300)
    assert again.returncode == 0, err
    assert f"{first} already done, {len(study.cases) - first} to run" in err
    _one_line_per_case(out, study)
    assert metrics_table(out)["status"].count("ok") == len(study.cases)


LOOP_STUDY = """study:
  closed_loop:
    controllers: [anti_jerk, designed]
    profiles: [tip_in]
  axes:
    vehicle.mass_kg: [1400.0, 1680.0]
"""


def test_a_closed_loop_study_runs_the_nominal_plants_controllers_on_each_case(tmp_path, tcp_cluster, params):
    from clutch_damper_ros.control import DrivelineController, run_closed_loop, tip_in_metrics
    from clutch_damper_ros.control.design import load_schedule

    study = load_study(write(tmp_path, LOOP_STUDY))
    summary = run_study(study, tmp_path / "out", scheduler=tcp_cluster[0])
    assert summary["run_now"] == 2 and summary["failed_now"] == 0
    table = pq.read_table(str(tmp_path / "out" / RESULTS)).to_pydict()
    schedule = load_schedule(tmp_path / "out" / "schedule.json")  # designed once, on the nominal plant
    assert sorted(schedule.gears) == [3]
    for row, mass in enumerate(table["vehicle.mass_kg"]):
        plant = params.with_overrides({"vehicle.mass_kg": mass})
        for law in ("anti_jerk", "designed"):  # the gains of the nominal plant, on this case's plant
            controller = DrivelineController(params, law, 1e-3, schedule=schedule)
            m = tip_in_metrics(run_closed_loop(plant, controller, 1, 0.6), 0.05, 100.0)
            assert table[f"{law}.tip_in.peak_damper_torque_nm"][row] == m["peak_damper_torque_nm"]
            assert table[f"{law}.tip_in.residual_peak_to_peak_nm"][row] == m["residual_peak_to_peak_nm"]
            assert table[f"{law}.tip_in.unstable"][row] == 0.0
    # a heavier car: the nominal gains meet it later, but the designed loop still holds the demand
    assert table["designed.tip_in.time_to_90_percent_s"][1] >= table["designed.tip_in.time_to_90_percent_s"][0]
