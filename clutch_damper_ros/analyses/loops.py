"""Test-bench hysteresis loops for each damper model and speed (what `clutch-damper hysteresis`
runs)."""

from __future__ import annotations

from typing import Callable

from ..model.parameters import Parameters
from ..runs.runner import run_scenario
from ..inputs.scenarios import bench_hysteresis
from ..units import rpm_to_rad_per_s
from ..model.simulation import Result


def run_loops(params: Parameters, models: list[str], speeds_rpm: list[float], amplitude: float | None,
              frequency: float | None, mean: float | None, cycles: int | None,
              each: Callable[[str, float, Result], None] | None = None,
              progress: Callable[[str], Callable[[float, float], None]] | None = None) -> list[dict]:
    """The last cycle of each loop: its figures (analysis.loop_figures) and its rows.
    ``each(model, rpm, result)`` sees every run; ``progress(label)`` makes a run's progress
    callback."""
    from .measures import last_cycle, loop_figures

    loops = []
    for model in models:
        p = params.with_overrides({"damper.model": model})
        for rpm in speeds_rpm:
            scenario = bench_hysteresis(p, rpm_to_rad_per_s(rpm), amplitude, frequency, mean, cycles)
            result = run_scenario(p, scenario, progress=None if progress is None else progress(f"hysteresis {model} {rpm:.0f} rpm"))
            if each is not None:
                each(model, rpm, result)
            rows = last_cycle(result, scenario.bench.frequency_hz)
            figures = loop_figures(result.windup_rad[rows], result.damper_torque_pump_side_nm[rows],
                                   result.time_s[rows], scenario.bench.frequency_hz)
            loops.append({"model": model, "engine_speed_rpm": rpm, **figures.as_dict(),
                          "windup_rad": result.windup_rad[rows], "torque_nm": result.damper_torque_pump_side_nm[rows]})
    return loops
