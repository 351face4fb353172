"""Runs of the model: offline in chunks (runner) and live a tick at a time (live), from one
set-up (Simulation.start).  No ROS import."""

from .runner import ScenarioRun, run_scenario

__all__ = ["ScenarioRun", "run_scenario"]
