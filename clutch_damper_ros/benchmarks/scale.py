"""Benchmarks of long runs and of studies (doc/long-runs.md, doc/studies.md).

``long_runs``: `clutch-damper simulate` of the shipped drive cycle for each duration, each in its
own process (its peak memory from the kernel, ``wait4``), against a 1 s run measured the same
way: wall time, peak memory, and the kernel's own share.

``studies``: one study on a LocalCluster of 1 and of 2 worker processes, in the same run: the
per-case overhead beyond the simulation itself, the speed-up of two workers over one, and the
wall time of the whole study; and, as the machine's own limit, the same cases on 2 plain
processes against 1.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROAD = ("road.rolling_resistance_coefficient=0.012", "road.drag_area_m2=0.65")


def _simulate(out: Path, duration: float) -> dict:
    command = [sys.executable, "-m", "clutch_damper_ros.cli", "simulate", "--profile", "drive_cycle_3rd",
               "--duration", f"{duration:g}", "--out", str(out)] + [a for kv in ROAD for a in ("--set", kv)]
    started = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - started
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"simulate --duration {duration:g} failed: {process.stderr.read().decode()[-2000:]}")
    summary = json.loads((out / "summary.json").read_text())
    table_bytes = sum(p.stat().st_size for p in (out / "run.parquet").glob("*.parquet"))
    return {"duration_s": duration, "process_wall_s": wall, "run_wall_s": summary["wall_time_s"],
            "kernel_wall_s": summary["simulation_wall_time_s"], "peak_memory_mb": usage.ru_maxrss / 1024.0,
            "rows": summary["rows_written"], "table_mb": table_bytes / 1e6}


_IN_MEMORY = """
import sys
from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.runs import run_scenario
from clutch_damper_ros.inputs.scenarios import from_profile
p = load_parameters(overrides=list(sys.argv[2:]))
run_scenario(p, from_profile(p, "drive_cycle_3rd", float(sys.argv[1])))
"""


def in_memory_baseline(duration: float) -> dict:
    """The run as it was before streaming: every step held in memory (run_scenario's default)."""
    started = time.perf_counter()
    process = subprocess.Popen([sys.executable, "-c", _IN_MEMORY, f"{duration:g}", *ROAD], stderr=subprocess.PIPE)
    _, status, usage = os.wait4(process.pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"in-memory baseline failed: {process.stderr.read().decode()[-2000:]}")
    return {"duration_s": duration, "process_wall_s": time.perf_counter() - started,
            "peak_memory_mb": usage.ru_maxrss / 1024.0}


def long_runs(out: Path, durations: list[float], keep_tables: bool = False, baseline_s: float = 120.0) -> list[dict]:
    import shutil

    rows = []
    print(f"{'simulated':>10}{'process wall':>14}{'run wall':>10}{'kernel':>9}{'peak memory':>13}{'rows':>10}"
          f"{'table':>10}")
    for duration in [1.0, *durations]:
        folder = out / f"simulate_{duration:g}s"
        shutil.rmtree(folder, ignore_errors=True)
        row = _simulate(folder, duration)
        rows.append(row)
        print(f"{duration:>9g}s{row['process_wall_s']:>13.1f}s{row['run_wall_s']:>9.1f}s{row['kernel_wall_s']:>8.1f}s"
              f"{row['peak_memory_mb']:>10.0f} MB{row['rows']:>10}{row['table_mb']:>7.0f} MB", flush=True)
        if not keep_tables:
            shutil.rmtree(folder / "run.parquet", ignore_errors=True)
    base = rows[0]
    for row in rows[1:]:
        row["memory_over_1s_run"] = row["peak_memory_mb"] / base["peak_memory_mb"]
        row["real_time_factor"] = row["duration_s"] / row["process_wall_s"]
        print(f"{row['duration_s']:g} s: real-time factor {row['real_time_factor']:.0f} (whole process), kernel "
              f"{row['duration_s'] / row['kernel_wall_s']:.0f}; peak memory x{row['memory_over_1s_run']:.2f} the "
              f"1 s run's; the table {row['table_mb'] / row['duration_s'] * 1e3:.0f} kB per simulated s")
    if len(rows) > 2:
        shortest, longest = rows[1], rows[-1]
        print(f"peak memory, {shortest['duration_s']:g} s against {longest['duration_s']:g} s: "
              f"{shortest['peak_memory_mb'] / longest['peak_memory_mb'] - 1:+.1%}")
    if baseline_s > 0:
        held = in_memory_baseline(baseline_s)
        growth = (held["peak_memory_mb"] - base["peak_memory_mb"]) / (baseline_s - base["duration_s"])
        held["growth_mb_per_simulated_s"] = growth
        rows.append({"baseline": "in memory, every step", **held})
        print(f"baseline, the whole run in memory (every step): {baseline_s:g} s simulated peaks at "
              f"{held['peak_memory_mb']:.0f} MB, {growth:.1f} MB more per simulated second; an hour would need "
              f"about {(base['peak_memory_mb'] + growth * 3600) / 1024:.1f} GB")
    return rows


def _cases_in_a_process(spec: dict, cases: list[dict]) -> float:
    from ..studies.sweep import run_cases, warm_up

    warm_up()
    started = time.perf_counter()
    run_cases(spec, cases)
    return time.perf_counter() - started


def plain_process_scaling(study, processes: int = 2) -> float:
    """The machine's own limit, without Dask: the study's cases split over ``processes`` plain
    processes started together, against all of them in one (best of 2 each)."""
    from concurrent.futures import ProcessPoolExecutor

    spec, cases = study.spec(), study.cases
    share = -(-len(cases) // processes)
    parts = [cases[k:k + share] for k in range(0, len(cases), share)]

    def timed(n: int, work: list) -> float:
        best = float("inf")
        for _ in range(2):
            with ProcessPoolExecutor(n) as pool:
                pool.submit(_cases_in_a_process, spec, cases[:1]).result()  # start and load the kernel
                started = time.perf_counter()
                list(pool.map(_cases_in_a_process, [spec] * len(work), work))
                best = min(best, time.perf_counter() - started)
        return best

    return timed(1, [cases]) / timed(processes, parts)


def studies(out: Path, study_name: str, worker_counts: list[int]) -> list[dict]:
    import shutil

    from ..studies.study import load_study, resolve_study_path
    from ..studies.sweep import run_study

    study = load_study(resolve_study_path(study_name))
    rows = []
    for workers in worker_counts:
        folder = out / f"{study.name}_{workers}workers"
        shutil.rmtree(folder, ignore_errors=True)
        summary = run_study(study, folder, workers=workers)
        import pyarrow.parquet as pq

        table = pq.read_table(str(folder / "results.parquet")).to_pydict()
        simulation = sum(table["simulation_time_s"])
        in_task = sum(table["wall_time_s"])
        cases = len(study.cases)
        row = {"workers": workers, "cases": cases, "setup_s": summary["setup_s"], "cases_wall_s": summary["cases_wall_s"],
               "study_wall_s": summary["wall_s"], "simulation_per_case_ms": 1e3 * simulation / cases,
               "in_task_per_case_ms": 1e3 * in_task / cases,
               "overhead_per_case_ms": 1e3 * (summary["cases_wall_s"] * workers - simulation) / cases}
        rows.append(row)
        print(f"{workers} worker(s): {cases} cases in {row['cases_wall_s']:.2f} s (+{row['setup_s']:.1f} s to start "
              f"the cluster and load the kernel; whole study {row['study_wall_s']:.1f} s); simulation "
              f"{row['simulation_per_case_ms']:.2f} ms a case, overhead beyond it {row['overhead_per_case_ms']:.2f} ms "
              f"a case ({row['in_task_per_case_ms'] - row['simulation_per_case_ms']:.2f} ms of it inside the task)",
              flush=True)
    by = {r["workers"]: r for r in rows}
    if 1 in by and 2 in by:
        plain = plain_process_scaling(study, 2)
        rows.append({"baseline": "2 plain processes against 1, the same cases, no Dask", "speed_up": plain})
        print(f"speed-up of 2 workers over 1: x{by[1]['cases_wall_s'] / by[2]['cases_wall_s']:.2f}; of 2 plain "
              f"processes over 1 on the same cases, measured just after: x{plain:.2f} (on {os.cpu_count()} cores)")
    return rows
