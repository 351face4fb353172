"""ros2 launch clutch_damper_ros damper.launch.py [scenario:=paper_step] [real_time_factor:=1.0]

Starts damper_node with the installed config/default.yaml.  For ROS 2 installs only: the
project's own runs and tests do not use launch (it is not on PyPI).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("clutch_damper_ros"), "config", "default.yaml")
    scenario = LaunchConfiguration("scenario")
    rtf = LaunchConfiguration("real_time_factor")
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="none", description="none | paper_step | hysteresis"),
        DeclareLaunchArgument("real_time_factor", default_value="1.0", description="0 = as fast as possible"),
        Node(package="clutch_damper_ros", executable="damper_node", name="clutch_damper", output="screen",
             parameters=[config, {"scenario": scenario, "real_time_factor": rtf}]),
    ])
