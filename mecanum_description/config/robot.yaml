# The default robot: the thesis's two-plate Mecanum base with four Dynamixel XL430-W250-T servos
# in velocity mode and an 11.1 V 3S LiPo (see shared/seed/SUMMARY.md). The thesis gives no
# dimensions or masses; every number below is an assumption, stated with its reason.
#
# This file is the single source of truth for the robot: the xacro
# (mecanum_description/urdf/mecanum.urdf.xacro) reads it, the URDF it expands to feeds the
# MuJoCo model (mecanum_sim) and mecanum_kinematics.urdf.geometry_from_urdf (the controller's R,
# lx, ly); the drive, tracker and hardware driver take their limits from it.
# Units: SI (m, kg, s, rad, N.m). Load and validate with mecanum_description.load_robot_config.

name: mecanum_xl430

chassis:
  # Half wheelbase and half track of a small two-plate chassis (wheelbase 0.20 m, track 0.24 m):
  # the size of a TurtleBot3-class base that carries a Pi 4, an OpenCR and a 3S battery.
  lx_m: 0.10
  ly_m: 0.12
  # Plates: 0.24 x 0.18 m leaves 15 mm between a plate edge and each 30 mm wide wheel.
  plate_length_m: 0.24
  plate_width_m: 0.18
  plate_thickness_m: 0.005
  # Lower plate carries the servos at axle height; upper plate 60 mm above (Pi 4 + OpenCR between).
  plate_gap_m: 0.06
  # Everything but the wheels: 2 acrylic plates 2 x 80 g, 4 servos 4 x 57.2 g (datasheet),
  # OpenCR 60 g, Raspberry Pi 4 46 g, 3S 5500 mAh LiPo 370 g, standoffs/cables 50 g.
  mass_kg: 0.915

wheel:
  # 80 mm Mecanum wheel: at the servo's velocity limit (6.36 rad/s) it rolls at 0.254 m/s, above
  # the thesis's V_max = 0.22 m/s (5.5 rad/s, 92 % of the 57 rpm no-load speed).
  radius_m: 0.04
  # Width of the hub (the rollers stick out beyond it), a typical 80 mm wheel.
  width_m: 0.03
  # 3D-printed hub plus the servo horn; the rollers' mass is counted separately.
  hub_mass_kg: 0.03

rollers:
  # Passive rollers per wheel at 45 degrees (X arrangement). 10 is the choice of the roller-count
  # study in bench/sim_speed.py: geometric height ripple r_c (1/cos(pi/2N) - 1) = 0.35 mm (< 0.5 mm),
  # and the simulation still runs well above 25x real time. 8 rollers ripple 0.55 mm.
  count: 10
  # Roller radius at its middle; its centre then sits wheel.radius_m - radius_m = 28 mm from the
  # axle. The roller length is derived in the xacro (flattest rolling envelope, see there).
  radius_m: 0.012
  # Plastic roller with a rubber skin, hollow for its axle pin.
  mass_kg: 0.004

imu:
  # The IMU is on the OpenCR, mounted at the chassis centre on the lower plate (its top face).
  xyz_m: [0.0, 0.0, 0.0075]

servo:
  model: XL430-W250-T
  # Datasheet at 11.1 V (the thesis's battery): 1.4 N.m stall torque, 57 rpm no-load speed.
  stall_torque_nm: 1.4
  no_load_speed_rad_s: 5.969     # 57 rpm * 2 pi / 60
  # Velocity Limit register (44) default 265 units of 0.229 rpm: commands are clamped to this.
  velocity_limit_rad_s: 6.354918   # = 60.685 rpm; mecanum_drive clamps to the same
  # Proportional gain of the velocity loop, as a fraction of full voltage per rad/s of error:
  # full voltage (and so the speed-torque line) at 1 rad/s of error. Stiffer loops make MuJoCo's
  # wheel-floor contact chatter at a 2 ms step (measured: gain 2 with this inertia makes a
  # stopped robot hop; the bound is about timestep * stall_torque * (gain + 1/no_load_speed)
  # / reflected_inertia < 4).
  velocity_gain_per_rad_s: 1.0
  # Integral part of the loop (the XL430's velocity I gain), as a soft spring from the wheel to
  # the integral of the command, with its own small share of the voltage. Without it a stopped
  # wheel creeps (~0.3 mm/s) down the slope of the roller envelope; 0.1 N.m holds about eight
  # times the largest such torque (m g / 4 times the envelope's slope, ~0.012 N.m). The lag is
  # clamped at hold_torque / hold_stiffness (0.01 rad) whenever a command is applied: anti-windup,
  # so after a saturated run the wheel catches up at most 0.01 rad (0.4 mm) once stopped.
  hold_stiffness_nm_per_rad: 10.0
  hold_torque_nm: 0.1
  # Reflected rotor inertia (rotor ~1.5e-8 kg m^2 times the 258.5:1 gear ratio squared): gives
  # the servo's ~4 ms mechanical time constant (inertia * no-load speed / stall torque).
  reflected_inertia_kg_m2: 0.001

limits:
  # The thesis's V_max and W_max (its Tables II-IV): what the tracker and mecanum_drive command at
  # most. The wheel speed limit is the servo's velocity_limit_rad_s above.
  max_linear_speed_m_s: 0.22
  max_angular_speed_rad_s: 2.84
  # Wheel acceleration the controllers may command: 25 rad/s^2 = 1 m/s^2 (0.1 g) of the robot,
  # far below both the torque limit (4 x 1.4 N.m / 0.04 m on ~1.3 kg) and the roller-floor
  # friction limit (mu g ~ 9.8 m/s^2), so the wheels never slip on a command step.
  max_wheel_acceleration_rad_s2: 25.0

simulation:
  # Chosen with bench/sim_speed.py: 2 ms keeps the validation tests within their bounds and the
  # default model above 25x real time on one core.
  timestep_s: 0.002
  # Rubber on a hard floor.
  friction: 1.0
  # Passive roller bearings: a little viscous friction and armature keep the tiny rollers
  # (inertia ~3e-7 kg m^2) stable at a 2 ms step without slowing them measurably.
  roller_damping_nm_s: 0.00002
  roller_armature_kg_m2: 0.000002
  # Newton solver with a pyramidal cone and few iterations: exact enough for rolling contact, fast.
  solver_iterations: 20
  cone: pyramidal

# Wheel odometry calibration: true over wheel-odometry motion per body axis, measured in the
# MuJoCo simulation by `mecanum-bringup calibrate --write` on 2026-12-14 01:01 UTC.
# On a real robot, replace them with factors from measured runs (docs/odometry.md).
odometry:
  scale_x: 1.00444    # forward
  scale_y: 0.98629    # sideways
  scale_yaw: 0.99638  # turning (wheel heading only)

# The realistic profile (`--realism realistic`; mecanum_sim parameter `realism`): how the real
# robot's sensors, link and build differ from the ideal simulation. Each number names its source;
# "assumption" marks numbers no data sheet gives. Read by mecanum_description.realism.
realism:
  imu:
    # The OpenCR 1.0's IMU: early boards carry an MPU-9250, later ones an ICM-20648; the vendored
    # OpenCR IMU library (libraries/IMU, imu_selector.cpp) probes the MPU-9250 first, then the
    # ICM-20648. Figures are the ICM-20648's (DS-000179): the noisier of the two (MPU-9250,
    # PS-MPU-9250A-01: 0.01 deg/s/rtHz, 300 ug/rtHz).
    gyro_noise_density_deg_s_rt_hz: 0.015   # ICM-20648 data sheet, rate noise spectral density
    # The library sets the 51 Hz gyro DLPF (noise bandwidth ~80 Hz) and averages 3 samples at
    # 200 Hz (IMU.cpp, FILTER_NUM 3): about 80 / 3 Hz of white noise per reported sample.
    gyro_bandwidth_hz: 27.0
    gyro_range_deg_s: 2000.0                # IMU library: GYRO_FULLSCALE_2000DPS, 16-bit signed
    gyro_reported_rad_s_per_lsb: 0.0010642  # firmware kGyroFactor (as TurtleBot3): 0.1 % low
    gyro_deadband_lsb: 3                    # IMU.cpp zeroes |rate| <= 3 LSB (0.18 deg/s)
    # Start-up calibration (ICM20648.cpp/MPU9250.cpp gyro_common): 512 samples averaged and
    # truncated to whole LSB (>> 9) leave 0..1 LSB, drawn per robot; plus the drift after it
    # (warm-up): assumption, a std of 0.05 deg/s.
    gyro_residual_bias_std_deg_s: 0.05
    gyro_bias_random_walk_deg_s_rt_s: 0.0003  # assumption: typical consumer MEMS rate random walk
    gyro_scale_std: 0.005                     # assumption: 0.5 % sensitivity error (std)
    accel_noise_density_ug_rt_hz: 230.0       # ICM-20648 data sheet
    # IMU library: ACCEL_BW_50HZ. The simulator reads the mean specific force over each state
    # period (a 10 ms boxcar, about 44 Hz), not MuJoCo's instantaneous sensor (mecanum_sim/core.py).
    accel_bandwidth_hz: 50.0
    accel_range_g: 2.0                        # IMU library: ACCEL_FULLSCALE_2G, 16-bit signed
  servo:
    position_ticks_per_rev: 4096   # XL430 e-manual: Present Position (132), 0.088 deg/tick
    velocity_unit_rpm: 0.229       # XL430 e-manual: Goal/Present Velocity (104/128) unit
    # Lag of the servo's own velocity loop (PI, default gains) on a goal step: assumption, 20 ms,
    # +-20 % between servos; the e-manual gives the gains, not the response under load.
    time_constant_s: 0.02
    time_constant_tolerance: 0.2
  link:
    # Pi -> OpenCR: USB full-speed CDC frame 1 ms; the command waits for the next 100 Hz servo
    # cycle (0..10 ms, the host and the board are not synchronised): fixed 4 ms here plus a
    # uniform jitter of 0..4 ms (assumption: the hw node polls right after the board's cycle);
    # sync write of 4 goals at 1 Mbps: 0.3 ms.
    command_latency_s: 0.004
    command_jitter_s: 0.004
    command_latency_tolerance_s: 0.002   # per robot (USB host, scheduling): assumption
    # The sync read answers (4 servos, return delay 250 x 2 us each at the e-manual default) and
    # the USB poll: the state is about 2 ms old when published.
    state_latency_s: 0.002
    missed_cycle_probability: 0.002      # a lost sync read or USB transfer every ~5 s: assumption
  tolerances:                # the robot as built (uniform +-): `--seed N` draws one
    wheel_radius_rel: 0.01   # 3D-printed hubs and rubber rollers: +-1 % effective radius
    lx_m: 0.002              # hand-drilled chassis plates: +-2 mm
    ly_m: 0.002              # the same for the track
    mass_rel: 0.1            # battery and cabling: +-10 %
    com_offset_m: 0.01       # battery placement: +-10 mm in x and y
    friction_rel: 0.2        # floor and roller rubber: +-20 %
    roller_damping_rel: 0.5  # roller bearings: +-50 %

# Noise model of the wheel odometry and of the wheel + IMU filter (mecanum_kinematics.noise,
# .fusion; docs/odometry.md). What /odom's covariance claims comes from these numbers, and the
# NEES of bench/estimation.py checks the claim against the true pose.
estimation:
  # XL430 Present Position (register 132): 4096 ticks per revolution.
  encoder_ticks_per_rev: 4096
  # Fitted by bench/fit_estimation_noise.py (2026-12-25) on realistic robots seeds 100-103, three
  # thesis trajectories each on wheel feedback, from the wheel increments against the true ones
  # (docs/odometry.md); bench/estimation.py validates them on other seeds (0, 1, ...).
  # Roller slip left once a robot's own scale errors and heading coupling (below) are taken out,
  # per axis (x, y, yaw; the yaw's as a velocity at the lever lx + ly): std k of the wheel
  # surface speed plus a per m/s^2, persisting tau. Fitted (maximum likelihood) on whole runs,
  # the horizon the end-of-run NEES checks; the correlation times come from windows of 0.5-8 s.
  # Over such short windows x and y slip more (x: k 0.011 with a 0.0095 s; y: 0.006, 0.0115 s):
  # it depends on the direction of travel and largely cancels over a closed path, which a
  # random-walk slip cannot express. The heading's slip is the same on both horizons (windows
  # 0.0028, whole runs 0.0029) with the coupling taken out, and short-lived (0.1 s) by the fit;
  # its correlation time is 2 s all the same: in a yaw transient the wheels' heading rate lags
  # the chassis' by 20-40 ms, and a filter told 0.1 s follows it and makes the heading loop of
  # a tracker on it oscillate at ~3 Hz (fused feedback, lemniscate seeds 1-3: 42-75 mm mean
  # error against 9-12 mm with 2 s; docs/odometry.md).
  slip_fraction: [0.0134, 0.0147, 0.0029]
  slip_per_accel_s: [0.0, 0.0, 0.0]   # whole runs: no acceleration share left to see
  slip_correlation_s: [0.5, 0.5, 2.0]
  # Wheels of unequal radius count a turn while the robot translates: per metre of forward and of
  # sideways travel the wheels' heading misses kx, ky rad, a constant of the robot. The +-1 %
  # radii (uniform) give a std of 0.0131 rad/m on each (Monte Carlo over the draws); the four fitted
  # robots read 0.016 and 0.018 (RMS of -0.011..+0.025 rad/m). It is the heading error of
  # fixed-heading runs that follows the path and comes back with it; the fused filter learns it
  # from the gyro. Prior: the tolerances' figure.
  heading_coupling_std_rad_m: [0.0131, 0.0132]
  # Per-axis scale errors of a realistic robot against the calibrated kinematics (the odometry
  # section above, from the nominal robot): the RMS over the four fitted robots, x 0.62 %, y 1.65 %
  # (the +-1 % wheel radii alone give 0.29 %; the rest is the roller slip of a robot whose mass,
  # friction and roller damping differ from the nominal one: y reads -0.8 to -2.9 % on all four);
  # yaw from the tolerances (radii and lx + ly +-2 mm: 0.79 %), as fixed-heading runs do not turn.
  scale_std: [0.0062, 0.0165, 0.0079]
  # How fast the body velocity may change between two samples: the drive's wheel acceleration
  # limit (25 rad/s^2 = 1 m/s^2; 25 x 0.04 / 0.22 = 4.5 rad/s^2 in rotation).
  accel_std_m_s2: 1.0
  angular_accel_std_rad_s2: 4.5
  # A robot whose four encoders all stand still (no tick in a sample) is held by the servos'
  # position hold: it creeps at most ~0.3 mm/s without the hold (servo: section above) and far
  # less with it; 1e-4 m/s and 1e-4 rad/s (0.006 deg/s) leave a margin. This is what lets the
  # filter learn the gyro bias while the robot stands.
  standstill_std: [1.0e-4, 1.0e-4, 1.0e-4]
  # The OpenCR's gyro as the realism: section models it (ICM-20648, the noisier of the two chips
  # the board carries): 0.015 deg/s/sqrt(Hz); 16-bit at +-2000 deg/s reported at
  # 0.0010642 rad/s per LSB; the bias left by the start-up calibration (truncation to whole LSB,
  # 0..1 LSB, plus 0.05 deg/s of warm-up drift: together a spread of 1.07e-3 rad/s); bias random
  # walk 0.0003 deg/s/sqrt(s); sensitivity 0.5 % (std). The firmware reports |rate| <= 3 LSB
  # as 0 (IMU.cpp): the filter takes such a reading as censored (somewhere in the deadband).
  gyro_noise_density_rad_s_sqrt_hz: 2.618e-4   # 0.015 deg/s/sqrt(Hz)
  gyro_quantization_rad_s: 1.0642e-3          # one reported LSB
  gyro_bias_std_rad_s: 1.07e-3                # sqrt((0.05 deg/s)^2 + (1 LSB)^2 / 3)
  gyro_bias_walk_rad_s_sqrt_s: 5.24e-6        # 0.0003 deg/s/sqrt(s)
  gyro_scale_std: 0.005                       # 0.5 %
  gyro_deadband_rad_s: 3.2e-3    # 3 LSB x 1.0642e-3 rad/s, rounded up (3 LSB still inside)
  gyro_bandwidth_hz: 27.0        # 51 Hz DLPF (~80 Hz noise bandwidth), 3 samples averaged
  # The board samples the rate once per state interval; the wheels and the heading stand for
  # the interval's mean. The chassis' yaw rate wobbles between samples (rollers), so a sample's
  # true rate differs from the mean by 3.7e-3 rad/s (std; 3x the sensor's own noise):
  # bench/fit_estimation_noise.py (2026-12-22), from the true rate of seeds 100-103.
  gyro_rate_alias_std_rad_s: 3.74e-3
