"""Analyses on top of the model and its runs: linearisation and modes (linear), engine-order
isolation, loop figures (measures), runs with their outputs (run), bench loops, calibration.
No ROS import."""
