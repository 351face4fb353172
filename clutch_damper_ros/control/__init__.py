"""Driveline controllers and the in-process closed loop (no ROS import).

    from clutch_damper_ros.control import DrivelineController, run_closed_loop
"""

from .closed_loop import LoopRun, run_closed_loop, tip_in_metrics
from .controllers import LAWS, PROFILES, Command, DemandProfile, DrivelineController, demand_profile
from .driveline import TwoInertiaDriveline, two_inertia_driveline

__all__ = ["LoopRun", "run_closed_loop", "tip_in_metrics", "LAWS", "PROFILES", "Command", "DemandProfile",
           "DrivelineController", "demand_profile", "TwoInertiaDriveline", "two_inertia_driveline"]
