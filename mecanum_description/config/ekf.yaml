# robot_localization's ekf_node for this robot: the wheel odometry's twist and the OpenCR's z gyro.
#
# An alternative to mecanum_drive's own filter (odom_source: fused) for stacks built around
# robot_localization. Run on the robot (a full ROS 2 Jazzy install; robot_localization is not on
# PyPI, so this file is not exercised by the test suite):
#   mecanum_drive with odom_source: wheels, use_imu_heading: false, publish_tf: false
#     (the ekf owns odom -> base_link), robot_state_publisher with the URDF (base_link -> imu_link);
#   ros2 run robot_localization ekf_node --ros-args --params-file ekf.yaml
# The fused estimate comes out on odometry/filtered.
#
# Why these choices:
# - two_d_mode: a ground robot; z, roll and pitch are fixed (the drive gives them 1e-9).
# - From /odom only vx, vy, wz (its twist), never its pose: the pose is the integral of the same
#   twist, and fusing both would count the wheels twice. vy must be fused: a Mecanum base moves
#   sideways. The twist covariance mecanum_drive publishes comes from robot.yaml's estimation:
#   section (encoder quantisation through the kinematic pseudo-inverse, slip growing with speed and
#   acceleration, the robot-as-built scale tolerance); it is never zero, which robot_localization
#   needs to weigh the wheels against the gyro.
# - From /imu only the z rate: the OpenCR's yaw is integrated from the same gyro (no
#   magnetometer), so fusing it as well would count the gyro twice; its linear acceleration is noisy
#   and biased on a 1 kg base and adds nothing the wheels do not give better. The IMU message's
#   angular_velocity_covariance is the gyro's white noise at the poll rate (robot.yaml).
# - What robot_localization cannot do, and mecanum_drive's filter does: estimate the gyro bias
#   (left after the start-up calibration, about 0.1 deg/s) and the wheels' scale errors. Here the
#   heading drifts with the bias while the robot turns; at rest the wheels' wz = 0 holds it.
ekf_filter_node:
  ros__parameters:
    frequency: 50.0
    sensor_timeout: 0.1
    two_d_mode: true
    publish_tf: true
    map_frame: map
    odom_frame: odom
    base_link_frame: base_link
    world_frame: odom

    odom0: odom
    #              x      y      z      roll   pitch  yaw
    #              vx     vy     vz     vroll  vpitch vyaw
    #              ax     ay     az
    odom0_config: [false, false, false, false, false, false,
                   true,  true,  false, false, false, true,
                   false, false, false]
    odom0_differential: false
    odom0_relative: false
    odom0_queue_size: 10

    imu0: imu
    imu0_config: [false, false, false, false, false, false,
                  false, false, false, false, false, true,
                  false, false, false]
    imu0_differential: false
    imu0_relative: false
    imu0_queue_size: 10
    imu0_remove_gravitational_acceleration: true
