"""What drives a run: scenarios (the paper's experiments, the bench) and input profiles (files).
Above the model, below the runs; no ROS import."""

from .scenarios import Scenario, bench_hysteresis, from_profile, named, paper_step, tip_in_tip_out

__all__ = ["Scenario", "bench_hysteresis", "from_profile", "named", "paper_step", "tip_in_tip_out"]
