"""Noise models of the wheel odometry and the IMU, from the robot's ``estimation:`` section.

What ``/odom`` claims as its covariance is built from these, so they must describe the robot:

- the encoders' quantisation (4096 ticks per revolution);
- roller slip, a velocity error that grows with the wheel surface speed and the acceleration and
  persists for ``slip_correlation_s`` (so its effect does not shrink with a higher sample rate);
- the robot as built: per-axis scale errors of the kinematics (wheel radii, lx + ly), constant
  for one robot, so their position error grows with the distance itself, not its square root;
- the gyro: white noise, quantisation, a bias left after calibration and its random walk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from mecanum_description import DEFAULT_ROBOT
from mecanum_description.robot import EstimationConfig
from mecanum_kinematics.geometry import MecanumGeometry

FloatArray = NDArray[np.float64]

_E = DEFAULT_ROBOT.estimation


@dataclass(frozen=True)
class OdometryNoise:
    """Noise of the wheel odometry (defaults: the packaged robot's ``estimation:`` section).

    Attributes:
        encoder_resolution_rad: One encoder tick, rad.
        slip_fraction: Std of the slip velocity per unit of wheel surface speed, per axis
            (x, y, yaw; the yaw's as a velocity at the lever ``lx + ly``).
        slip_per_accel_s: Extra std of the slip velocity per m/s^2 of acceleration, per axis, s.
        slip_correlation_s: Persistence of a slip, per axis, s.
        scale_std: Std of the per-axis scale errors (x, y, yaw) of the robot as built.
        heading_coupling_std_rad_m: Std of the heading error the wheels count per metre of
            forward and of sideways travel (wheels of unequal radius), rad/m.
        accel_std_m_s2: Std of the linear acceleration (for the filter's velocity), m/s^2.
        angular_accel_std_rad_s2: Std of the angular acceleration, rad/s^2.
        standstill_std: Std of ``(vx, vy, wz)`` of a robot whose encoders all stand still,
            m/s and rad/s (creep under the servos' hold).
    """

    encoder_resolution_rad: float = 2.0 * math.pi / _E.encoder_ticks_per_rev
    slip_fraction: tuple[float, float, float] = _E.slip_fraction
    slip_per_accel_s: tuple[float, float, float] = _E.slip_per_accel_s
    slip_correlation_s: tuple[float, float, float] = _E.slip_correlation_s
    scale_std: tuple[float, float, float] = _E.scale_std
    heading_coupling_std_rad_m: tuple[float, float] = _E.heading_coupling_std_rad_m
    accel_std_m_s2: float = _E.accel_std_m_s2
    angular_accel_std_rad_s2: float = _E.angular_accel_std_rad_s2
    standstill_std: tuple[float, float, float] = _E.standstill_std

    @classmethod
    def from_config(cls, config: EstimationConfig) -> OdometryNoise:
        """The wheel noise of a robot YAML's ``estimation:`` section."""
        return cls(
            encoder_resolution_rad=2.0 * math.pi / config.encoder_ticks_per_rev,
            slip_fraction=config.slip_fraction,
            slip_per_accel_s=config.slip_per_accel_s,
            slip_correlation_s=config.slip_correlation_s,
            scale_std=config.scale_std,
            heading_coupling_std_rad_m=config.heading_coupling_std_rad_m,
            accel_std_m_s2=config.accel_std_m_s2,
            angular_accel_std_rad_s2=config.angular_accel_std_rad_s2,
            standstill_std=config.standstill_std,
        )

    def scale_covariance(self) -> FloatArray:
        """Prior covariance of the per-axis scale errors, shape (3, 3)."""
        return np.diag(np.square(np.asarray(self.scale_std, dtype=np.float64)))

    def coupling_covariance(self) -> FloatArray:
        """Prior covariance of the heading coupling ``(kx, ky)``, shape (2, 2), (rad/m)^2.

        Wheels of unequal radius count a turn while the robot translates: the wheels' heading
        increment is the true one minus ``kx dx + ky dy`` (the body's forward and sideways
        increments). It is constant for one robot, so the heading error it makes follows the
        displacement and comes back with it over a closed path, unlike the slip.
        """
        return np.diag(np.square(np.asarray(self.heading_coupling_std_rad_m, dtype=np.float64)))

    def velocity_covariance(
        self,
        geometry: MecanumGeometry,
        calibration: FloatArray,
        twist: FloatArray,
        *,
        accel_m_s2: float,
        dt_s: float,
    ) -> FloatArray:
        """Covariance of the body velocity the wheels give over one sample (white equivalent).

        Args:
            geometry: The kinematics (its pseudo-inverse maps wheel noise to the body).
            calibration: Per-axis factors applied to the body increment, shape (3,).
            twist: The body velocity of the sample ``(vx, vy, wz)``, shape (3,).
            accel_m_s2: Size of the linear acceleration over the sample, m/s^2.
            dt_s: Sample interval, s.

        Returns:
            Shape (3, 3), (m/s)^2 and (rad/s)^2; scale errors excluded (they are states). It is
            diagonal (:meth:`velocity_variances`).
        """
        cx, cy, cw = np.asarray(calibration, dtype=np.float64).tolist()
        vx, vy, wz = np.asarray(twist, dtype=np.float64).tolist()
        variances = self.velocity_variances(
            geometry, (cx, cy, cw), (vx, vy, wz), accel_m_s2=accel_m_s2, dt_s=dt_s
        )
        return np.diag(variances)

    def velocity_variances(
        self,
        geometry: MecanumGeometry,
        calibration: tuple[float, float, float],
        twist: tuple[float, float, float],
        *,
        accel_m_s2: float,
        dt_s: float,
    ) -> tuple[float, float, float]:
        """The diagonal of :meth:`velocity_covariance`, in floats (the odometry's 100 Hz path).

        The covariance is diagonal: the encoders' noise, independent per wheel, maps through
        the pseudo-inverse, whose rows are orthogonal; the slip terms are per axis.
        """
        # Quantisation: both ends of the increment are rounded, uniform over one tick.
        wheel_var = 2.0 * self.encoder_resolution_rad**2 / 12.0 / dt_s**2
        gain_x, gain_y, gain_yaw = geometry.twist_variance_gains
        scale_x, scale_y, scale_yaw = calibration
        lever = geometry.lx + geometry.ly
        vx, vy, wz = twist
        surface = abs(vx) + abs(vy) + lever * abs(wz)
        kx, ky, kyaw = self.slip_fraction
        ax, ay, ayaw = self.slip_per_accel_s
        tx, ty, tyaw = self.slip_correlation_s
        # A slip correlated over tau integrates like white noise of variance 2 sigma^2 tau / dt.
        slip_x = kx * surface + ax * accel_m_s2
        slip_y = ky * surface + ay * accel_m_s2
        slip_yaw = (kyaw * surface + ayaw * accel_m_s2) / lever
        return (
            wheel_var * (scale_x * scale_x * gain_x) + 2.0 * slip_x * slip_x * tx / dt_s,
            wheel_var * (scale_y * scale_y * gain_y) + 2.0 * slip_y * slip_y * ty / dt_s,
            wheel_var * (scale_yaw * scale_yaw * gain_yaw)
            + 2.0 * slip_yaw * slip_yaw * tyaw / dt_s,
        )


@dataclass(frozen=True)
class ImuNoise:
    """Noise of the z gyro (defaults: the packaged robot's ``estimation:`` section).

    Attributes:
        noise_density_rad_s_sqrt_hz: White rate noise density, rad/s/sqrt(Hz).
        quantization_rad_s: Output step, rad/s.
        bias_std_rad_s: Std of the bias at start (after the start-up calibration), rad/s.
        bias_walk_rad_s_sqrt_s: Bias random walk, rad/s/sqrt(s).
        scale_std: Std of the sensitivity error (a fraction).
        deadband_rad_s: Rates at most this large are reported as 0, rad/s (0: no deadband).
        bandwidth_hz: Noise bandwidth of one reported sample, Hz.
        rate_alias_std_rad_s: Std of a sample's true rate about the mean rate of the interval
            it stands for, rad/s: the board samples the rate, the wheels integrate it, and the
            chassis' rate wobbles between samples (rollers). It adds to each sample's noise.
    """

    noise_density_rad_s_sqrt_hz: float = _E.gyro_noise_density_rad_s_sqrt_hz
    quantization_rad_s: float = _E.gyro_quantization_rad_s
    bias_std_rad_s: float = _E.gyro_bias_std_rad_s
    bias_walk_rad_s_sqrt_s: float = _E.gyro_bias_walk_rad_s_sqrt_s
    scale_std: float = _E.gyro_scale_std
    deadband_rad_s: float = _E.gyro_deadband_rad_s
    bandwidth_hz: float = _E.gyro_bandwidth_hz
    rate_alias_std_rad_s: float = _E.gyro_rate_alias_std_rad_s

    @classmethod
    def from_config(cls, config: EstimationConfig) -> ImuNoise:
        """The gyro noise of a robot YAML's ``estimation:`` section."""
        return cls(
            noise_density_rad_s_sqrt_hz=config.gyro_noise_density_rad_s_sqrt_hz,
            quantization_rad_s=config.gyro_quantization_rad_s,
            bias_std_rad_s=config.gyro_bias_std_rad_s,
            bias_walk_rad_s_sqrt_s=config.gyro_bias_walk_rad_s_sqrt_s,
            scale_std=config.gyro_scale_std,
            deadband_rad_s=config.gyro_deadband_rad_s,
            bandwidth_hz=config.gyro_bandwidth_hz,
            rate_alias_std_rad_s=config.gyro_rate_alias_std_rad_s,
        )

    def sample_var(self) -> float:
        """Variance of one reported rate sample (white noise in its bandwidth, quantisation)."""
        return (
            self.noise_density_rad_s_sqrt_hz**2 * self.bandwidth_hz
            + self.quantization_rad_s**2 / 12.0
            + self.rate_alias_std_rad_s**2
        )

    def mean_rate_var(self, dt_s: float) -> float:
        """Variance of the gyro's mean rate over ``dt_s`` (at least one sample's).

        Samples closer than the noise bandwidth allows are correlated: a mean over less than
        ``1 / bandwidth`` is no better than one sample.
        """
        # The alias is taken at its full size: one sample per interval (the state rate).
        return self.still_rate_var(dt_s) + self.rate_alias_std_rad_s**2

    def still_rate_var(self, dt_s: float) -> float:
        """Variance of the gyro's mean rate over ``dt_s`` on a standing robot (no rate wobble).

        :meth:`mean_rate_var` without the alias: a robot held still by its servos does not
        wobble, so only the sensor's own noise and quantisation dither the firmware's deadband.
        """
        white = self.noise_density_rad_s_sqrt_hz**2 * min(self.bandwidth_hz, 1.0 / dt_s)
        return white + self.quantization_rad_s**2 / 12.0

    @cached_property
    def deadband_bias_gain(self) -> float:
        """How much of the bias a heading integrated from the reported rates drifts by, 0..1.

        While the robot holds its heading the firmware reports most rates as 0 (within its
        deadband), yet the chassis' rate wobble (``rate_alias_std_rad_s``) and the sensor's
        noise dither the deadband, so part of the bias still gets through: the mean reported
        rate of a true rate ``r ~ N(0, wobble^2 + noise^2)`` plus a bias ``b``, rounded to whole
        LSB with the deadband zeroed, is ``m(b)``. Returned: the gain ``sqrt(E[m(b)^2] / E[b^2])``
        over the bias prior ``N(0, bias_std^2)``, the factor on the drift's std. 1 without a
        deadband; 0.85 for the packaged figures (0.82 for their wobble alone, docs/odometry.md).
        """
        lsb, band = self.quantization_rad_s, self.deadband_rad_s
        if not (band > 0.0 and lsb > 0.0):
            return 1.0
        sigma = self.dither_std_rad_s
        # The bias prior on Gauss-Hermite nodes; the reported rate on the LSB grid.
        nodes, weights = np.polynomial.hermite_e.hermegauss(40)
        bias = self.bias_std_rad_s * nodes
        reach = band + 8.0 * sigma + 4.0 * self.bias_std_rad_s
        k = np.arange(-math.ceil(reach / lsb), math.ceil(reach / lsb) + 1)
        reported = np.where(np.abs(k * lsb) <= band, 0.0, k * lsb)
        upper = ((k[None, :] + 0.5) * lsb - bias[:, None]) / sigma
        lower = ((k[None, :] - 0.5) * lsb - bias[:, None]) / sigma
        chance = normal_cdf(upper) - normal_cdf(lower)
        mean = chance @ reported
        gain = math.sqrt(float(weights @ mean**2) / float(weights @ bias**2))
        return min(1.0, gain)

    @cached_property
    def dither_std_rad_s(self) -> float:
        """Std of what dithers the deadband of a moving robot: its rate wobble and the noise."""
        return math.sqrt(
            self.rate_alias_std_rad_s**2 + self.noise_density_rad_s_sqrt_hz**2 * self.bandwidth_hz
        )

    @cached_property
    def dither_rate_rad_s(self) -> float:
        """Below this reported rate the deadband is dithered (:attr:`deadband_bias_gain`), rad/s."""
        return self.deadband_rad_s + 2.0 * self.dither_std_rad_s

    def rate_covariance_3x3(self, rate_hz: float) -> list[float]:
        """``sensor_msgs/Imu.angular_velocity_covariance`` of samples at ``rate_hz`` (row-major)."""
        var = self.mean_rate_var(1.0 / rate_hz)
        return [var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, var]


def normal_cdf(u: FloatArray) -> FloatArray:
    """The standard normal distribution function, elementwise."""
    erf = np.vectorize(math.erf, otypes=[np.float64])
    out: FloatArray = 0.5 * (1.0 + erf(u / math.sqrt(2.0)))
    return out


@dataclass(frozen=True)
class EstimationNoise:
    """Everything the fusion filter needs to know of the sensors' noise."""

    wheels: OdometryNoise = field(default_factory=OdometryNoise)
    imu: ImuNoise = field(default_factory=ImuNoise)

    @classmethod
    def from_config(cls, config: EstimationConfig) -> EstimationNoise:
        """The noise of a robot YAML's ``estimation:`` section."""
        return cls(OdometryNoise.from_config(config), ImuNoise.from_config(config))
