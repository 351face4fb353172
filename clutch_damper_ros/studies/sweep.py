"""Running a study on Dask: cases to workers, results to a journal as they finish, a table at the end.

- ``run_case`` is what a worker runs: parameters, scenario, the run in chunks, the metrics.  It
  never raises: a case the validation refuses, or that diverges, comes back ``failed`` with the
  reason.  Each worker process compiles (or loads from numba's cache) the kernel once, on its
  first case, and keeps the parameter file and profiles it read.
- ``run_study`` sends the cases not yet in ``OUT/cases.jsonl`` to the scheduler (a
  ``LocalCluster`` of processes by default, or the one at ``scheduler``) in batches of a few
  cases per task, and appends each result to the journal the moment its batch arrives (one
  JSON line per case, flushed at once, fsynced at least every 0.5 s).  A study
  stopped by Ctrl-C or a crash resumes where it stopped; a line cut short by the crash is
  ignored.  A case whose worker died is run again by Dask on another worker; the journal keeps
  one line per case id.
- At the end ``OUT/results.parquet``: a row per case, its parameters, metrics, status and wall time.
"""

from __future__ import annotations

import functools
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable

from .metrics import METRICS, MetricsAccumulator
from .study import Study

JOURNAL = "cases.jsonl"
RESULTS = "results.parquet"
SYNC_INTERVAL_S = 0.5
SUSPECT_RESIDUAL = 1e-3  # energy_residual_relative beyond this: the case's step is too coarse
BATCH_MAX = 25  # cases per task at most
TASKS_PER_WORKER = 8  # at least this many tasks per worker, for balance


# --- on a worker ----------------------------------------------------------------------------------
@functools.lru_cache(maxsize=8)
def _base_parameters(config: str | None):
    from ..model.parameters import load_parameters

    return load_parameters(config)


def _nominal(spec: dict):
    """The study's nominal plant: its config with the fixed values (what a closed-loop study's
    controllers are designed on)."""
    base = _base_parameters(spec["config"])
    return base.with_overrides(spec["fixed"]) if spec["fixed"] else base


def _scenario(spec: dict, params):
    """The study's scenario: a built-in name, or a profile's path (validated against this case's gears)."""
    from ..inputs.scenarios import named
    from .study import SCENARIOS

    name = spec["scenario"]
    return named(params, name if name in SCENARIOS else "profile", spec["duration_s"], profile=name)


def _last_change_s(scenario) -> float:
    if scenario.profile is not None:
        return math.nan if scenario.profile.repeat else float(scenario.profile.time_s[-1])
    return max((s.time_s for s in scenario.steps), default=0.0)


def run_case(spec: dict, case: dict) -> dict:
    """One case, start to end; a dict with ``status`` ok or failed (and ``reason``), the metrics,
    ``wall_time_s`` (the whole call) and ``simulation_time_s`` (the run alone)."""
    started = time.perf_counter()
    row: dict[str, Any] = {"case_id": case["case_id"], "status": "ok", "reason": "", "worker_pid": os.getpid()}
    try:
        params = _base_parameters(spec["config"]).with_overrides({**spec["fixed"], **case["values"]},
                                                                  origin=f"case {case['case_id']}")
        if spec.get("closed_loop"):  # the case's plant in closed loop with the nominal plant's controllers
            from .loops import run_loop_case

            clock = time.perf_counter()
            row.update(run_loop_case(_nominal(spec), params, spec["closed_loop"]))
            row["simulation_time_s"] = time.perf_counter() - clock
            row["wall_time_s"] = time.perf_counter() - started
            return row
        values, row["simulation_time_s"] = _scenario_metrics(params, _scenario(spec, params))
        row.update({name: values[name] for name in spec["metrics"] if name in values})
        for name, extra in (spec.get("also") or {}).items():
            clock = time.perf_counter()
            more = _also_metrics(params.with_overrides(extra["set"]) if extra["set"] else params, extra)
            row.update({f"{name}.{m}": more[m] for m in extra["metrics"]})
            row["simulation_time_s"] += time.perf_counter() - clock
    except Exception as exc:  # recorded, never raised: one bad case must not stop a study
        row.update(status="failed", reason=f"{type(exc).__name__}: {exc}")
        row.update({name: math.nan for name in spec["metrics"]})
        row["simulation_time_s"] = math.nan
    row["wall_time_s"] = time.perf_counter() - started
    return row


def _scenario_metrics(params, scenario) -> tuple[dict[str, float], float]:
    """A scenario's metrics (studies/metrics.py) from its run's chunks as they come, and the run's
    wall time, s."""
    from ..runs.runner import ScenarioRun

    run = ScenarioRun(params, scenario, record_interval_s=1.0 / params["publish_rate_hz"])
    metrics = MetricsAccumulator(scenario, _last_change_s(scenario))
    for chunk in run.chunks():
        metrics.add(chunk)
    return metrics.values(run.sim.statistics()), run.wall_time_s


def _also_metrics(params, extra: dict) -> dict[str, float]:
    """An extra run's metrics (study.also): a scenario's, as the case's own, or a steady
    response's: the engine's first order in engine.orders at the gearbox input and the crank, rpm."""
    if "isolation" in extra:
        from ..analyses.isolation import steady_response
        from ..units import rad_per_s_to_rpm

        at = extra["isolation"]
        response = steady_response(params, int(at["gear"]), at["engine_speed_rpm"], at["mean_torque_nm"])
        gearbox = rad_per_s_to_rpm(response.speed_amplitude_rad_per_s["gearbox"][0])
        engine = rad_per_s_to_rpm(response.speed_amplitude_rad_per_s["engine"][0])
        return {"gearbox_speed_amplitude_rpm": gearbox, "engine_speed_amplitude_rpm": engine,
                "gearbox_to_engine_speed_ratio": gearbox / engine if engine else math.nan}
    return _scenario_metrics(params, _scenario({"scenario": extra["scenario"], "duration_s": extra["duration_s"]},
                                               params))[0]


def run_cases(spec: dict, cases: list[dict]) -> list[dict]:
    """A batch of cases in one task: Dask's cost per task (a few ms of scheduling and of
    fetching the result) is then shared."""
    return [run_case(spec, case) for case in cases]


def warm_up() -> float:
    """Compile (or load) the kernel in this process; returns the seconds it took."""
    from ..model.simulation import compile_kernel

    return compile_kernel()


# --- the journal --------------------------------------------------------------------------------
def designed_schedule(spec: dict, out: Path):
    """The designed controller of a closed-loop study: designed once, on the nominal plant (the
    study's config and fixed values), for the profiles' gears; saved as OUT/schedule.json."""
    from ..control.design import design_schedule
    from .loops import gears_of

    nominal = _nominal(spec)
    loop = spec["closed_loop"]
    schedule = design_schedule(nominal, gears_of(nominal, loop["profiles"]),
                               loop["period_ticks"] / nominal["publish_rate_hz"])
    schedule.save(out / "schedule.json")
    return schedule


def read_journal(out: Path) -> dict[str, dict]:
    """case id -> its result line; a line cut short by a crash is skipped, the first line of an id kept."""
    done: dict[str, dict] = {}
    path = out / JOURNAL
    if not path.exists():
        return done
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict) and "case_id" in row:
            done.setdefault(row["case_id"], row)
    return done


class Journal:
    def __init__(self, out: Path):
        self.path = out / JOURNAL
        self._file = open(self.path, "a", encoding="utf-8")
        self._synced = time.monotonic()
        if self.path.stat().st_size and not self.path.read_bytes().endswith(b"\n"):
            self._file.write("\n")  # after a line cut short: start clean

    def append(self, row: dict) -> None:
        """The line reaches the OS at once (a crash of the process loses nothing) and the disk
        within SYNC_INTERVAL_S (a crash of the machine loses at most that)."""
        self._file.write(json.dumps(row, allow_nan=True) + "\n")
        self._file.flush()
        if time.monotonic() - self._synced > SYNC_INTERVAL_S:
            self.sync()

    def sync(self) -> None:
        os.fsync(self._file.fileno())
        self._synced = time.monotonic()

    def close(self) -> None:
        self._file.close()


# --- the study ----------------------------------------------------------------------------------
def _client(scheduler: str | None, workers: int):
    from dask.distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout="10s"), None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=40)
    return Client(cluster), cluster


def run_study(study: Study, out: Path, scheduler: str | None = None, workers: int = 2,
              report: Callable[[str], None] | None = None) -> dict:
    """Run the study's unfinished cases; returns a summary (cases, done before, run now, failed, walls)."""
    from dask.distributed import as_completed

    say = report or (lambda text: None)
    out.mkdir(parents=True, exist_ok=True)
    (out / "study.json").write_text(json.dumps({"name": study.name, "source": study.source, "spec": study.spec(),
                                                "varied": study.varied, "cases": len(study.cases)}, indent=1) + "\n")
    done = read_journal(out)
    todo = [c for c in study.cases if c["case_id"] not in done]
    say(f"study {study.name}: {len(study.cases)} cases, {len(study.cases) - len(todo)} already done, {len(todo)} to run")
    started = time.perf_counter()
    summary = {"cases": len(study.cases), "done_before": len(study.cases) - len(todo), "run_now": 0, "failed_now": 0}
    if todo:
        client, cluster = _client(scheduler, workers)
        journal = Journal(out)
        try:
            n_workers = len(client.scheduler_info()["workers"])
            summary["workers"] = n_workers
            say(f"scheduler {client.scheduler.address}: {n_workers} workers")
            client.run(warm_up)  # every worker compiles or loads the kernel before the clock starts
            spec = study.spec()
            if spec["closed_loop"] and "designed" in spec["closed_loop"]["controllers"]:
                spec["closed_loop"]["schedule_json"] = designed_schedule(spec, out).to_json()
            summary["setup_s"] = time.perf_counter() - started
            spec = client.scatter(spec, broadcast=True)
            clock = time.perf_counter()
            size = max(1, min(BATCH_MAX, -(-len(todo) // (n_workers * TASKS_PER_WORKER))))
            batches = {f"cases-{todo[k]['case_id']}-{len(todo[k:k + size])}": todo[k:k + size]
                       for k in range(0, len(todo), size)}
            # pure=False: a batch sent again after a resume is run, not looked up
            futures = [client.submit(run_cases, spec, cases, key=key, pure=False) for key, cases in batches.items()]
            last_report = 0.0
            ids = {case["case_id"] for case in study.cases}  # the journal may hold an earlier study's cases too
            for future, rows in as_completed(futures, with_results=True, raise_errors=False):
                if not isinstance(rows, list):  # e.g. KilledWorker: the batch took down worker after worker
                    error = future.exception()
                    rows = [{"case_id": c["case_id"], "status": "failed", "reason": f"{type(error).__name__}: {error}",
                             "wall_time_s": math.nan, "simulation_time_s": math.nan} for c in batches[future.key]]
                for row in rows:
                    journal.append(row)
                    done[row["case_id"]] = row
                    summary["run_now"] += 1
                    summary["failed_now"] += row["status"] != "ok"
                now = time.perf_counter()
                if now - last_report > 1.0 or summary["run_now"] == len(todo):
                    last_report = now
                    say(f"[sweep] {len(ids & done.keys())} / {len(study.cases)} cases ({summary['failed_now']} failed), "
                        f"{now - clock:.1f} s")
            journal.sync()
            summary["cases_wall_s"] = time.perf_counter() - clock
        except KeyboardInterrupt:
            summary["interrupted"] = True
            say(f"[sweep] interrupted: {len({c['case_id'] for c in study.cases} & done.keys())} of "
                f"{len(study.cases)} cases done; run again to go on")
            write_results(study, out, done)
            raise
        finally:
            journal.close()
            client.close()
            if cluster is not None:
                cluster.close()
    summary["wall_s"] = time.perf_counter() - started
    write_results(study, out, done)
    return summary


def write_results(study: Study, out: Path, done: dict[str, dict]) -> Path:
    """OUT/results.parquet: the study's cases in order, each with its values and its result."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = []
    for case in study.cases:
        result = done.get(case["case_id"])
        row = {"case_id": case["case_id"], "sample": case["sample"], **{k: case["values"].get(k) for k in study.varied}}
        if result is None:
            row.update(status="pending", reason="", wall_time_s=math.nan, simulation_time_s=math.nan)
            row.update({m: math.nan for m in study.metrics})
        else:
            row.update({k: result.get(k, math.nan) for k in ("status", "reason", "wall_time_s", "simulation_time_s")})
            row.update({m: result.get(m, math.nan) for m in study.metrics})
        rows.append(row)
    columns = ["case_id", "sample", *study.varied, "status", "reason", *study.metrics, "wall_time_s", "simulation_time_s"]
    table = pa.table({c: [r[c] for r in rows] for c in columns},
                     metadata={"clutch_damper_ros.study": json.dumps({"name": study.name, "source": study.source})})
    path = out / RESULTS
    pq.write_table(table, str(path))
    return path


def print_summary(study: Study, out: Path, summary: dict, file=sys.stdout) -> None:
    import pyarrow.parquet as pq

    table = pq.read_table(str(out / RESULTS)).to_pydict()
    ok = [i for i, s in enumerate(table["status"]) if s == "ok"]
    failed = [i for i, s in enumerate(table["status"]) if s == "failed"]
    print(f"{study.name}: {len(ok)} ok, {len(failed)} failed, {summary['cases'] - len(ok) - len(failed)} pending "
          f"of {summary['cases']} cases; {summary['run_now']} run now in {summary['wall_s']:.1f} s", file=file)
    for metric in study.metrics:
        values = [table[metric][i] for i in ok if table[metric][i] is not None and math.isfinite(table[metric][i])]
        if values:
            print(f"  {metric:<34} min {min(values):12.5g}  max {max(values):12.5g}", file=file)
    residual = table.get("energy_residual_relative")
    if residual is not None:  # the ledger's closure: a case far from it needs a smaller step
        loose = [i for i in ok if residual[i] is not None and residual[i] > SUSPECT_RESIDUAL]
        if loose:
            print(f"  {len(loose)} cases close their energy ledger only within "
                  f"{max(residual[i] for i in loose):.1%} (> {SUSPECT_RESIDUAL:g}): not converged in the step; "
                  f"rerun them with a smaller integrator.time_step_s", file=file)
    for i in failed[:5]:
        print(f"  failed {table['case_id'][i]}: {table['reason'][i]}", file=file)
    if len(failed) > 5:
        print(f"  ... and {len(failed) - 5} more failed cases (see {out / RESULTS})", file=file)


__all__ = ["METRICS", "run_case", "run_study", "read_journal", "write_results", "print_summary"]
