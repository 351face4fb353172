"""The model core, physics only: parameters, arc spring, friction, powertrain, the kernel and the
simulation state; plain Python + numpy + a numba kernel, no ROS import.  Inputs (scenarios,
profiles) are in ``clutch_damper_ros.inputs``, runs in ``clutch_damper_ros.runs``:

    from clutch_damper_ros.model import load_parameters
    from clutch_damper_ros.inputs import paper_step
    from clutch_damper_ros.runs import run_scenario
    params = load_parameters()
    run_scenario(params, paper_step(params)).damper_torque_pump_side_nm.max()
"""

from .parameters import ParameterError, Parameters, load_parameters
from .simulation import Result, Simulation

__all__ = ["ParameterError", "Parameters", "load_parameters", "Result", "Simulation"]
