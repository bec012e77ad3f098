<?xml version="1.0"?>
<!--
  Four-wheel Mecanum base with passive rollers (X arrangement), parameterised by a robot YAML.

  Expand:  xacro mecanum.urdf.xacro [config_file:=/path/to/robot.yaml]
  (from Python: mecanum_description.urdf_text(path, xacro_args={"config_file": ...})).

  Frames (REP-105): base_link at the chassis centre, at axle height; x forward, y left, z up.
  Wheel joints wheel_{fl,fr,rl,rr}_joint, axis +y: a positive speed rolls the robot forward.
  Each wheel carries N rollers, each a continuous joint roller_<wheel>_<k>_joint. At the contact
  point (the bottom of the wheel) the roller axes point along (1, 1) for FL and RR and (1, -1) for
  FR and RL, in base_link: the X arrangement of mecanum_kinematics/geometry.py, for which
  FL = (vx - vy - L wz) / R.

  Rollers are cylinders here (their true outline for any URDF consumer); the MuJoCo model
  (mecanum_sim) gives them rounded ends (capsules of the same radius and overall length).
  Their centres sit r_c = R - r_r from the axle, so a roller's middle touches the floor at exactly
  the wheel radius R. A roller tilted 45 degrees reaches deeper than its middle a little before
  and after it passes the bottom; the segment half-length h = sqrt(2) r_c tan(pi / 2N) puts those
  two deepest points evenly between the rollers, the flattest envelope such a roller allows
  (ripple r_c (1 / cos(pi / 2N) - 1)).
-->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="mecanum">
  <xacro:arg name="config_file" default="../config/robot.yaml"/>
  <xacro:property name="cfg" value="${xacro.load_yaml('$(arg config_file)')}"/>

  <xacro:property name="R" value="${cfg.wheel.radius_m}"/>
  <xacro:property name="lx" value="${cfg.chassis.lx_m}"/>
  <xacro:property name="ly" value="${cfg.chassis.ly_m}"/>
  <xacro:property name="n_rollers" value="${cfg.rollers.count}"/>
  <xacro:property name="r_r" value="${cfg.rollers.radius_m}"/>
  <xacro:property name="r_c" value="${R - r_r}"/>
  <xacro:property name="roller_h" value="${sqrt(2.0) * r_c * tan(pi / (2.0 * n_rollers))}"/>
  <xacro:property name="roller_length" value="${2.0 * (roller_h + r_r)}"/>
  <xacro:property name="roller_mass" value="${cfg.rollers.mass_kg}"/>
  <xacro:property name="hub_mass" value="${cfg.wheel.hub_mass_kg}"/>
  <xacro:property name="hub_width" value="${cfg.wheel.width_m}"/>
  <xacro:property name="hub_radius" value="${r_c - 0.5 * r_r}"/>
  <xacro:property name="plate_l" value="${cfg.chassis.plate_length_m}"/>
  <xacro:property name="plate_w" value="${cfg.chassis.plate_width_m}"/>
  <xacro:property name="plate_t" value="${cfg.chassis.plate_thickness_m}"/>
  <xacro:property name="plate_gap" value="${cfg.chassis.plate_gap_m}"/>
  <xacro:property name="body_mass" value="${cfg.chassis.mass_kg}"/>
  <xacro:property name="body_h" value="${plate_gap + plate_t}"/>
  <xacro:property name="s45" value="${sqrt(0.5)}"/>

  <material name="plate"><color rgba="0.85 0.85 0.82 1"/></material>
  <material name="hub"><color rgba="0.15 0.15 0.17 1"/></material>
  <material name="roller"><color rgba="0.95 0.55 0.10 1"/></material>
  <material name="servo"><color rgba="0.10 0.10 0.10 1"/></material>

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 ${0.5 * plate_gap}"/>
      <mass value="${body_mass}"/>
      <inertia ixx="${body_mass * (plate_w**2 + body_h**2) / 12.0}" ixy="0" ixz="0"
               iyy="${body_mass * (plate_l**2 + body_h**2) / 12.0}" iyz="0"
               izz="${body_mass * (plate_l**2 + plate_w**2) / 12.0}"/>
    </inertial>
    <xacro:macro name="plate" params="z">
      <visual>
        <origin xyz="0 0 ${z}"/>
        <geometry><box size="${plate_l} ${plate_w} ${plate_t}"/></geometry>
        <material name="plate"/>
      </visual>
      <collision>
        <origin xyz="0 0 ${z}"/>
        <geometry><box size="${plate_l} ${plate_w} ${plate_t}"/></geometry>
      </collision>
    </xacro:macro>
    <xacro:plate z="0"/>
    <xacro:plate z="${plate_gap}"/>
  </link>

  <link name="imu_link"/>
  <joint name="imu_joint" type="fixed">
    <parent link="base_link"/>
    <child link="imu_link"/>
    <origin xyz="${cfg.imu.xyz_m[0]} ${cfg.imu.xyz_m[1]} ${cfg.imu.xyz_m[2]}"/>
  </joint>

  <!-- Roller k of a wheel: joint frame rotated by phi about the wheel axis (y), so in its own
       frame the roller is the bottom one; there its axis is (1, s, 0)/sqrt(2). -->
  <xacro:macro name="rollers" params="wheel s k">
    <xacro:if value="${k &lt; n_rollers}">
      <xacro:property name="phi" value="${2.0 * pi * k / n_rollers}"/>
      <link name="roller_${wheel}_${k}_link">
        <inertial>
          <origin rpy="0 ${pi / 2.0} ${s * pi / 4.0}"/>
          <mass value="${roller_mass}"/>
          <inertia ixx="${roller_mass * (3.0 * r_r**2 + roller_length**2) / 12.0}" ixy="0" ixz="0"
                   iyy="${roller_mass * (3.0 * r_r**2 + roller_length**2) / 12.0}" iyz="0"
                   izz="${roller_mass * r_r**2 / 2.0}"/>
        </inertial>
        <visual>
          <origin rpy="0 ${pi / 2.0} ${s * pi / 4.0}"/>
          <geometry><cylinder radius="${r_r}" length="${roller_length}"/></geometry>
          <material name="roller"/>
        </visual>
        <collision name="roller_${wheel}_${k}_collision">
          <origin rpy="0 ${pi / 2.0} ${s * pi / 4.0}"/>
          <geometry><cylinder radius="${r_r}" length="${roller_length}"/></geometry>
        </collision>
      </link>
      <joint name="roller_${wheel}_${k}_joint" type="continuous">
        <parent link="wheel_${wheel}_link"/>
        <child link="roller_${wheel}_${k}_link"/>
        <origin xyz="${-r_c * sin(phi)} 0 ${-r_c * cos(phi)}" rpy="0 ${phi} 0"/>
        <axis xyz="${s45} ${s * s45} 0"/>
        <dynamics damping="${cfg.simulation.roller_damping_nm_s}" friction="0"/>
      </joint>
      <xacro:rollers wheel="${wheel}" s="${s}" k="${k + 1}"/>
    </xacro:if>
  </xacro:macro>

  <!-- One wheel: hub link on a continuous joint at (sx lx, sy ly, 0); s = roller axis sign. -->
  <xacro:macro name="wheel" params="wheel sx sy s">
    <link name="wheel_${wheel}_link">
      <inertial>
        <origin rpy="${pi / 2.0} 0 0"/>
        <mass value="${hub_mass}"/>
        <inertia ixx="${hub_mass * (3.0 * hub_radius**2 + hub_width**2) / 12.0}" ixy="0" ixz="0"
                 iyy="${hub_mass * (3.0 * hub_radius**2 + hub_width**2) / 12.0}" iyz="0"
                 izz="${hub_mass * hub_radius**2 / 2.0}"/>
      </inertial>
      <visual>
        <origin rpy="${pi / 2.0} 0 0"/>
        <geometry><cylinder radius="${hub_radius}" length="${hub_width}"/></geometry>
        <material name="hub"/>
      </visual>
      <collision>
        <origin rpy="${pi / 2.0} 0 0"/>
        <geometry><cylinder radius="${hub_radius}" length="${hub_width}"/></geometry>
      </collision>
    </link>
    <joint name="wheel_${wheel}_joint" type="continuous">
      <parent link="base_link"/>
      <child link="wheel_${wheel}_link"/>
      <origin xyz="${sx * lx} ${sy * ly} 0"/>
      <axis xyz="0 1 0"/>
      <limit effort="${cfg.servo.stall_torque_nm}" velocity="${cfg.servo.velocity_limit_rad_s}"/>
    </joint>
    <xacro:rollers wheel="${wheel}" s="${s}" k="0"/>
  </xacro:macro>

  <xacro:wheel wheel="fl" sx="1" sy="1" s="-1"/>
  <xacro:wheel wheel="fr" sx="1" sy="-1" s="1"/>
  <xacro:wheel wheel="rl" sx="-1" sy="1" s="1"/>
  <xacro:wheel wheel="rr" sx="-1" sy="-1" s="-1"/>
</robot>
