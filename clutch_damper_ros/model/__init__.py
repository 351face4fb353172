"""The model core: plain Python + numpy + a numba kernel, no ROS import.

    from clutch_damper_ros.model import load_parameters, paper_step, run_scenario
    result = run_scenario(load_parameters(), paper_step())
    result.damper_torque_pump_side_nm.max()
"""

from .parameters import ParameterError, Parameters, load_parameters
from .runner import ScenarioRun, run_scenario
from .scenarios import Scenario, bench_hysteresis, from_profile, paper_step, tip_in_tip_out
from .simulation import Result, Simulation

__all__ = [
    "ParameterError", "Parameters", "load_parameters", "Scenario", "bench_hysteresis",
    "paper_step", "tip_in_tip_out", "from_profile", "Result", "Simulation", "ScenarioRun", "run_scenario",
]
