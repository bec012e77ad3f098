<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <!-- One colcon package for the whole suite: setup.py installs the five Python packages
       (mecanum_kinematics, mecanum_sim, mecanum_trajectory, mecanum_hw, mecanum_bringup) and
       registers each of them in the ament index, with its executables under lib/<package>/,
       so `ros2 run mecanum_sim mecanum_sim` works. See docs/ros.md. -->
  <name>mecanum</name>
  <version>0.1.0</version>
  <description>
    ROS 2 Jazzy suite for four-wheel Mecanum robots: kinematics and wheel odometry, MuJoCo
    simulation with rollers, trajectory tracking, OpenCR/Dynamixel driver, rosbag recording and
    analysis.
  </description>
  <maintainer email="mecanum@example.org">mecanum developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>xacro</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- Not in rosdep: install with pip (see docs/ros.md): mujoco, rosbags, yourdfpy. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
