"""A scenario run offline with its outputs: streamed to a table chunk by chunk, the figures' series
and summary.json (what `clutch-damper simulate` writes)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .. import __version__
from ..model.parameters import Parameters
from ..units import m_per_s_to_kmh, rad_per_s_to_rpm
from ..model.simulation import Result


def run_summary(result: Result, stats: dict, first: dict, duration_s: float, residual_max_j: float,
                wall_s: float) -> dict:
    """summary.json: ``result`` is the run's last chunk (its last row is the end state)."""
    params = result.params
    input_work = float(result.ledger["input_work_j"][-1]) - first["ledger"]["input_work_j"]
    return {
        "scenario": result.scenario,
        "model": params["damper.model"],
        "formulation": params["arc_spring.formulation"],
        "elements": params.elements,
        "time_step_s": result.time_step_s,
        "duration_s": duration_s,
        "peak_damper_torque_nm": stats["peak_damper_torque_nm"],
        "peak_time_s": stats["peak_time_s"],
        "lowest_damper_torque_nm": stats["lowest_damper_torque_nm"],
        "lowest_time_s": stats["lowest_time_s"],
        "final_damper_torque_nm": float(result.damper_torque_pump_side_nm[-1]),
        "final_damper_torque_turbine_side_nm": float(result.damper_torque_turbine_side_nm[-1]),
        "engine_speed_rpm_initial": rad_per_s_to_rpm(first["engine_speed_rad_per_s"]),
        "engine_speed_rpm_final": rad_per_s_to_rpm(float(result.crank_speed_rad_per_s[-1])),
        "vehicle_speed_kmh_initial": m_per_s_to_kmh(first["vehicle_speed_rad_per_s"] * params["vehicle.tyre_radius_m"]),
        "vehicle_speed_kmh_final": m_per_s_to_kmh(float(result.speeds_rad_per_s[-1, 5]) * params["vehicle.tyre_radius_m"]),
        "real_time_factor": duration_s / wall_s if wall_s > 0 else float("inf"),
        "energy": {name: float(values[-1]) for name, values in result.ledger.items()},
        "energy_residual_relative": residual_max_j / input_work if input_work else 0.0,
        "integrator": stats,
        "config": params.source,
        "software_version": __version__,
        "note": "parameters are plausible passenger-car values calibrated to the paper's 145 N*m (doc/parameters.md)",
    }


def simulate_streamed(params: Parameters, scenario, out: Path, record_interval_s: float, chunk_s: float = 10.0,
                      progress=None, each=None) -> tuple[dict, Result, list]:
    """Run ``scenario`` chunk by chunk: each chunk goes to OUT/run.parquet (and to ``each``) and
    is let go; returns summary.json's content, the figures' series (decimation.py) and the
    snapshots along the spring.  Memory stays flat however long the run."""
    from ..runs.runner import ScenarioRun
    from ..recording.table import TableWriter
    from .decimation import Decimator

    run = ScenarioRun(params, scenario, record_interval_s, chunk_s=chunk_s)
    started = time.perf_counter()
    decimator = Decimator(run.total_steps // run.record_every + 2)
    writer, first, last, residual, lowest_rpm = None, None, None, 0.0, float("inf")
    try:
        for chunk in run.chunks(progress):
            if first is None:
                first = {"ledger": {k: float(v[0]) for k, v in chunk.ledger.items()},
                         "engine_speed_rad_per_s": float(chunk.crank_speed_rad_per_s[0]),
                         "vehicle_speed_rad_per_s": float(chunk.speeds_rad_per_s[0, 5])}
                writer = TableWriter(out / "run.parquet", chunk, scenario.name, replace=True)
            writer.write(chunk)
            if each is not None:
                each(chunk)
            decimator.add(chunk)
            residual = max(residual, float(np.max(np.abs(chunk.energy_residual_j(first["ledger"])))))
            lowest_rpm = min(lowest_rpm, rad_per_s_to_rpm(float(chunk.crank_speed_rad_per_s.min())))
            last = chunk
    finally:
        if writer is not None:
            writer.close()
    wall = time.perf_counter() - started  # simulation, table, figures' series, view
    duration = run.total_steps * run.sim.time_step_s
    summary = run_summary(last, run.sim.statistics(), first, duration, residual, run.wall_time_s)
    summary["wall_time_s"] = wall
    summary["real_time_factor_with_output"] = duration / wall if wall > 0 else float("inf")
    summary["simulation_wall_time_s"] = run.wall_time_s
    summary["rows_written"] = writer.rows
    summary["output_interval_s"] = run.record_every * run.sim.time_step_s
    summary["engine_speed_rpm_lowest"] = lowest_rpm
    if run.engine is not None:
        summary["engine"] = {"state": run.engine.state, "starts_s": run.engine.log.starts,
                             "stalls_s": run.engine.log.stalls, "full_load_clamped_ticks": run.engine.log.clamped_ticks}
    if run.clutch is not None:
        summary["clutch"] = {"locks_s": run.clutch.log.locks, "unlocks_s": run.clutch.log.unlocks,
                             "energy_kj": run.clutch.heat_j * 1e-3, "locked_at_end": run.clutch.locked}
    return summary, decimator.result(), decimator.snapshots()
