"""The model core: plain Python + numpy + a numba kernel, no ROS import.

    from clutch_damper_ros.model import load_parameters, paper_step, run_scenario
    result = run_scenario(load_parameters(), paper_step())
    result.damper_torque_pump_side_nm.max()
"""

from .parameters import ParameterError, Parameters, load_parameters
from .scenarios import Scenario, bench_hysteresis, paper_step
from .simulation import Result, Simulation, run_scenario

__all__ = [
    "ParameterError", "Parameters", "load_parameters", "Scenario", "bench_hysteresis",
    "paper_step", "Result", "Simulation", "run_scenario",
]
