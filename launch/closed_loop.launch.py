"""ros2 launch clutch_damper_ros closed_loop.launch.py [controller:=anti_jerk] [period_ticks:=1] [lockstep:=true]

damper_node and driveline_controller together (what `clutch-damper closed-loop` starts as two
processes).  For ROS 2 installs only: nothing in this repository's tests runs launch.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


def generate_launch_description():
    share = get_package_share_directory("clutch_damper_ros")
    plant = os.path.join(share, "config", "default.yaml")
    controller = os.path.join(share, "config", "controller.yaml")
    law, period, lockstep = (LaunchConfiguration(n) for n in ("controller", "period_ticks", "lockstep"))
    return LaunchDescription([
        DeclareLaunchArgument("controller", default_value="anti_jerk", description="open_loop | feedback | shaping | anti_jerk"),
        DeclareLaunchArgument("period_ticks", default_value="1", description="controller period in 1 ms ticks"),
        DeclareLaunchArgument("lockstep", default_value="true", description="true: the node waits for each command"),
        Node(package="clutch_damper_ros", executable="damper_node", name="clutch_damper", output="screen",
             parameters=[plant, {"lockstep": lockstep, "lockstep_period_ticks": period,
                                 "real_time_factor": PythonExpression(["0.0 if '", lockstep, "' == 'true' else 1.0"])}]),
        Node(package="clutch_damper_ros", executable="driveline_controller", name="driveline_controller",
             output="screen", parameters=[controller, {"controller": law, "period_ticks": period}]),
    ])
