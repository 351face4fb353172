"""Design studies: a study file (study.py), per-case metrics (metrics.py), and the sweep on Dask
(sweep.py).  study.py and metrics.py import neither ROS nor Dask."""
