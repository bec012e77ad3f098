<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <!-- One colcon package for the whole suite: setup.py installs the six Python packages
       (mecanum_description, mecanum_kinematics, mecanum_sim, mecanum_trajectory, mecanum_hw,
       mecanum_bringup) and registers each of them in the ament index, with this manifest
       (renamed) in share/<package>/ and its executables under lib/<package>/, so
       `ros2 run mecanum_sim mecanum_sim` and `ros2 pkg xml mecanum_sim` work. See docs/ros.md. -->
  <name>mecanum</name>
  <version>0.1.0</version>
  <description>
    ROS 2 Jazzy suite for four-wheel Mecanum robots: kinematics and wheel odometry, MuJoCo
    simulation with rollers, trajectory tracking, OpenCR/Dynamixel driver, rosbag recording and
    analysis.
  </description>
  <maintainer email="mecanum@example.org">mecanum developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every dependency by its rosdep key, so that rosdep install (see docs/ros.md) brings
       them on a ROS 2 Jazzy install. Keys ending in -pip are rosdep's pip keys. -->
  <buildtool_depend>python3-setuptools</buildtool_depend>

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
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- yourdfpy and osqp have no rosdep key: pip install them (see docs/ros.md). The sweep's
       ray and pyarrow are optional (pip install '.[sweep]'). -->

  <!-- `colcon test`: pytest with its plugins (timeouts), property
       tests, the render check, DynamixelSDK as an independent Protocol 2.0 peer. evo (the
       cross-check of the TUM files) has no key: its one check is skipped without it. mcap and
       mcap-ros2-support (the independent MCAP reader of the bag tests) have none: pip install. -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-pytest-rerunfailures</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-imageio</test_depend>
  <test_depend>dynamixel_sdk</test_depend>
  <test_depend>ros2launch</test_depend>
  <test_depend>ros2run</test_depend>
  <test_depend>ros2pkg</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
