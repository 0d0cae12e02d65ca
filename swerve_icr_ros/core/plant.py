"""
A deterministic model of the swerve robot: actuators, chassis and encoders (no ROS).

Per module the steer angle follows its command as a first-order lag with a rate limit,
the shortest way round, and the drive speed follows as a first-order lag saturated at
Psi_max. The chassis twist is the least-squares fit of the wheels' ground velocities (the
residual is scrub) and the pose integrates it exactly on SE(2). Encoders report the steer
angle, the wheel angle and both rates, with optional seeded Gaussian noise.
"""

from dataclasses import dataclass
import math
from typing import Optional, Sequence

import numpy as np

from swerve_icr_ros.core.kinematics import ForwardKinematics, SwerveGeometry
from swerve_icr_ros.core.parameters import check_ranges, parameter
from swerve_icr_ros.core.se2 import integrate_body_twist, Pose2D, wrap_angle


@dataclass(frozen=True)
class PlantConfig:
    """
    Actuator and sensor model.

    A time constant of 0 means the command is reached at once; a ``max_steer_rate`` of 0
    means unlimited. ``seed`` makes the encoder noise repeatable (None: a different run
    each time).
    """

    steer_time_constant: float = parameter(
        0.05, 'steer first-order lag; 0 = the command is reached at once', unit='s',
        low=0.0, high=10.0)
    max_steer_rate: float = parameter(6.0, 'steer rate limit; 0 = unlimited', unit='rad/s',
                                      low=0.0, high=1000.0)
    drive_time_constant: float = parameter(
        0.1, 'drive first-order lag; 0 = the command is reached at once', unit='s',
        low=0.0, high=10.0)
    steer_noise_std: float = parameter(0.0, 'steer encoder noise standard deviation',
                                       unit='rad', low=0.0, high=1.0)
    drive_noise_std: float = parameter(0.0, 'wheel rate encoder noise standard deviation',
                                       unit='rad/s', low=0.0, high=100.0)
    seed: Optional[int] = None

    def __post_init__(self):
        """Reject negative or non-finite model constants, naming them."""
        check_ranges(self)

    @classmethod
    def ideal(cls) -> 'PlantConfig':
        """Actuators that reach every command at once: the paper's kinematic simulation."""
        return cls(steer_time_constant=0.0, max_steer_rate=0.0, drive_time_constant=0.0)


def first_order_step(value, target, time_constant: float, dt: float):
    """
    Advance a first-order lag exactly over dt: value + (target - value)(1 - e^(-dt/tau)).

    A zero time constant reaches the target at once.
    """
    if time_constant <= 0.0:
        return target
    return value + (target - value) * (1.0 - math.exp(-dt / time_constant))


def wheel_angle_increment(speed, target, time_constant: float, dt: float):
    """
    Return the exact integral over dt of a wheel rate that lags from speed to target.

    target*dt + (speed - target)*tau*(1 - e^(-dt/tau)); with tau = 0 it is target*dt.
    """
    if time_constant <= 0.0:
        return target * dt
    return target * dt + (speed - target) * time_constant * (1.0 - math.exp(-dt / time_constant))


class SwervePlant:
    """The simulated robot. Call :meth:`command` with targets, then :meth:`step`."""

    def __init__(self, geometry: SwerveGeometry, config: PlantConfig = PlantConfig(),
                 pose: Pose2D = Pose2D(0.0, 0.0, 0.0)):
        """Start at ``pose`` at rest with every wheel straight ahead."""
        n = geometry.module_count
        self.geometry = geometry
        self.config = config
        self.pose = pose
        self.time = 0.0
        self.steer_angles = np.zeros(n)
        self.steer_rates = np.zeros(n)
        self.drive_speeds = np.zeros(n)
        self.drive_positions = np.zeros(n)
        self.body_twist = np.zeros(3)
        self.scrub = 0.0
        self._steer_targets = np.zeros(n)
        self._drive_targets = np.zeros(n)
        self._kinematics = ForwardKinematics(geometry)
        self._rng = np.random.default_rng(config.seed)

    def command(self, steer_angles: Sequence[float], drive_speeds: Sequence[float]) -> None:
        """
        Set the targets: steer angles (rad, NaN holds) and signed wheel rates (rad/s).

        A non-finite wheel rate counts as zero, the safe reading of a bad command.
        """
        steer = np.asarray(steer_angles, dtype=float)
        drive = np.asarray(drive_speeds, dtype=float)
        self._steer_targets = np.where(np.isfinite(steer), steer, self.steer_angles)
        self._drive_targets = np.where(np.isfinite(drive), drive, 0.0)

    def step(self, dt: float) -> None:
        """Advance the actuators and the chassis by ``dt`` seconds."""
        if not dt > 0.0:
            raise ValueError(f'dt must be > 0 s, got {dt}')
        cfg = self.config
        # Steer: lag toward the target along the shortest way round, then the rate limit.
        error = wrap_angle(self._steer_targets - self.steer_angles)
        move = first_order_step(0.0, error, cfg.steer_time_constant, dt)
        if cfg.max_steer_rate > 0.0:
            move = np.clip(move, -cfg.max_steer_rate * dt, cfg.max_steer_rate * dt)
        self.steer_angles = wrap_angle(self.steer_angles + move)
        self.steer_rates = move / dt
        # Drive: lag toward the target, saturated at Psi_max.
        limit = self.geometry.max_wheel_speed
        previous = self.drive_speeds
        target = np.clip(self._drive_targets, -limit, limit)
        self.drive_speeds = first_order_step(previous, target, cfg.drive_time_constant, dt)
        increment = wheel_angle_increment(previous, target, cfg.drive_time_constant, dt)
        self.drive_positions = self.drive_positions + increment
        # Chassis: the rigid twist that best explains the wheels, integrated on SE(2). The
        # pose moves by what the wheels rolled over the step (their mean rate), so that it
        # agrees with the wheel angles while the drive lags.
        twist, self.scrub = self._kinematics.body_twist(self.drive_speeds, self.steer_angles)
        self.body_twist = twist
        moved, _ = self._kinematics.body_twist(increment / dt, self.steer_angles)
        self.pose = integrate_body_twist(self.pose, moved[0], moved[1], moved[2], dt)
        self.time += dt

    def encoder_readings(self) -> tuple:
        """
        Return (steer angles, steer rates, wheel angles, wheel rates) as the sensors see them.

        Noise, if configured, is added to the steer angle and to both wheel signals; the
        wheel angle noise does not accumulate (it is a reading error, not slip).
        """
        cfg = self.config
        n = self.geometry.module_count
        steer = self.steer_angles
        wheel_rate = self.drive_speeds
        wheel_angle = self.drive_positions
        if cfg.steer_noise_std > 0.0:
            steer = wrap_angle(steer + self._rng.normal(0.0, cfg.steer_noise_std, n))
        if cfg.drive_noise_std > 0.0:
            wheel_rate = wheel_rate + self._rng.normal(0.0, cfg.drive_noise_std, n)
            wheel_angle = wheel_angle + self._rng.normal(0.0, cfg.drive_noise_std * 0.01, n)
        return steer.copy(), self.steer_rates.copy(), wheel_angle.copy(), wheel_rate.copy()
