<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>clutch_damper_ros</name>
  <version>0.1.0</version>
  <description>
    Discrete arc-spring clutch damper (one mass-spring element per coil turn, extended Dahl
    friction growing with centrifugal force) in a 6-DOF vehicle powertrain, simulated far faster
    than real time; offline command line, ROS 2 node, MCAP recording and Rerun views.
  </description>
  <maintainer email="maintainers@users.noreply.clutchdamperros.example">clutch_damper_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <!-- pip-installed keys (rosdep's python.yaml convention); where a rosdep source lacks them,
       pip install -r requirements.txt installs the same -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-rerun-sdk-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
