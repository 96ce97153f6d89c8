<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>anfitsmc_ros</name>
  <version>0.1.0</version>
  <description>
    Quadcopter trajectory tracking with an adaptive non-singular fast integral terminal sliding
    mode controller (ANFITSMC), its TSMC/FTSMC/PID baselines, a lockstep plant simulator, a
    MAVLink bridge to PX4/ArduPilot, rosbag2 (MCAP) flight recording and comparison reports.
  </description>
  <maintainer email="maintainers@anfitsmc-ros.dev">anfitsmc_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pandas</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <!-- Not in rosdep's base keys: installed with pip (requirements.txt). -->
  <exec_depend>python3-pymavlink</exec_depend>
  <exec_depend>python3-rosbags</exec_depend>
  <exec_depend>python3-cma</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
