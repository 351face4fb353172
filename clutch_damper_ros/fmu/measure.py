"""The FMU against the kernel on the paper's tip-in, in fmpy: agreement and real-time factors."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..runs.live import LiveRun, TickInputs
from ..model.parameters import Parameters


def run_importer(tool: str, path: Path, step: float, starts: dict | None = None, twice: bool = False,
                 speeds_file: Path | None = None, extra: tuple[str, ...] = ()) -> dict:
    """importers.py in a process of its own; its JSON result.  A process that does not exit 0
    fails, whatever it printed: the FMU must not take its host down (doc/fmu.md)."""
    import json
    import subprocess
    import sys

    command = [sys.executable, "-m", "clutch_damper_ros.fmu.importers", tool, str(path), repr(step)]
    command += list(extra) + [f"{k}={v!r}" for k, v in (starts or {}).items()] + (["--twice"] if twice else [])
    if speeds_file is not None:
        command = [sys.executable, "-m", "clutch_damper_ros.fmu.importers", "fmpy-speeds", str(path), repr(step),
                   str(speeds_file)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    line = next((l for l in done.stdout.splitlines() if l.startswith("RESULT ")), None)
    if line is None or done.returncode != 0:
        raise RuntimeError(f"{tool} run of {path} failed (exit {done.returncode}): {done.stdout[-2000:]} {done.stderr[-2000:]}")
    return json.loads(line[len("RESULT "):])


def kernel_tip_in(params: Parameters, communication_step_s: float) -> tuple[np.ndarray, float]:
    """The same run in the model itself, a 1 ms tick at a time: the torque at every
    communication point (t = 0 included), and the wall time."""
    live = LiveRun(params)
    every = int(round(communication_step_s / live.tick_s))
    out = [live.damper_torque_pump_side_nm]
    started = time.perf_counter()
    ticks = int(round(params["paper_step.duration_s"] / live.tick_s))
    for k in range(ticks):
        torque = params["paper_step.engine_torque_after_nm"] if k * live.tick_s >= params["paper_step.step_time_s"] - 1e-12 \
            else params["paper_step.engine_torque_before_nm"]
        live.tick(TickInputs(torque, 0.0, params["paper_step.gear"]))
        if (k + 1) % every == 0:
            out.append(live.damper_torque_pump_side_nm)
    return np.array(out), time.perf_counter() - started


def real_time_factors(path: Path, params: Parameters) -> list[str]:
    """The tip-in in fmpy at 1 ms and 10 ms communication steps, against the kernel in the same
    session: the largest difference and the real-time factors (stepping only)."""
    lines = []
    duration = params["paper_step.duration_s"]
    for step in (1e-3, 1e-2):
        run = run_importer("fmpy", path, step)["runs"][0]
        kernel, kernel_wall = kernel_tip_in(params, step)
        difference = float(np.abs(np.array(run["torque"]) - kernel).max())
        lines.append(f"communication step {step * 1e3:g} ms: fmpy real-time factor {duration / run['stepping_wall_s']:.0f}, "
                     f"the kernel's (LiveRun, 1 ms ticks) {duration / kernel_wall:.0f}; largest difference "
                     f"{difference:.2e} N*m over {len(run['torque'])} points")
    return lines


def flange_speeds_of_a_run(params: Parameters, communication_step_s: float):
    """The paper run's flange speeds as a damper-only FMU gets them, held over each step: the
    mean over the step, from the angles (n, 2), and the run's damper torque at the points."""
    from ..inputs import paper_step
    from ..runs import run_scenario

    h = params["integrator.time_step_s"]
    run = run_scenario(params, paper_step(params), record_interval_s=communication_step_s)
    angles = run.angles_rad[:, :2]
    means = np.diff(angles, axis=0) / np.diff(run.time_s)[:, None]
    assert abs(np.diff(run.time_s)[0] - communication_step_s) < 1e-9 * h
    return means, run.damper_torque_pump_side_nm
