"""From measurement to model (issue 12): measured loop files (loops.py).  No ROS import."""
