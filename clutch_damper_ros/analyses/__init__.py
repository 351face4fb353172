"""Analyses on top of the model: runs with their outputs, bench loops, calibration (no ROS import)."""
