"""The model as an FMI 2.0 co-simulation FMU (pythonfmu): build.py makes it, powertrain_slave.py
is what runs inside it.  No ROS import."""
