"""
The simulated implementation of :class:`~swerve_icr_ros.drive.interface.DriveIO`.

The plant model (:mod:`swerve_icr_ros.core.plant`) stands where the SPARK MAX bus stands
on the robot. Time passes only in the IO's own steps: each :meth:`SimDriveIO.read` after a
:meth:`SimDriveIO.write` advances the plant by one fixed ``dt``, so a simulation is exactly
repeatable whatever the machine's load, and the loop that drives it cannot tell it from the
robot.
"""

from dataclasses import dataclass
import math
from typing import Sequence

from swerve_icr_ros.core.parameters import check_ranges, parameter
from swerve_icr_ros.core.plant import SwervePlant
from swerve_icr_ros.core.se2 import Pose2D
from swerve_icr_ros.drive.interface import (DeviceStatus, DriveInputs, DriveIO,
                                            ModuleMeasurement, ModuleTarget, OK)
from swerve_icr_ros.drive.loop import DriveLoopConfig, UPDATE_RATE


@dataclass(frozen=True)
class SimConfig:
    """
    How the simulated hardware runs: its rate, start pose, clock and lockstep.

    Each tick advances the plant by 1/``update_rate`` s of simulated time; ticks come
    ``real_time_factor`` times faster than that on the wall clock. With ``publish_clock``
    messages carry the simulated time, also published on ``/clock``; with ``lockstep`` a
    tick waits for the command that answers the last odometry, so a closed loop through
    the controller is exactly repeatable.
    """

    update_rate: float = parameter(100.0, UPDATE_RATE, unit='Hz', low=1.0, high=10000.0)
    initial_x: float = parameter(0.0, 'start x in odom', unit='m', low=-1e6, high=1e6)
    initial_y: float = parameter(0.0, 'start y in odom', unit='m', low=-1e6, high=1e6)
    initial_yaw: float = parameter(0.0, 'start heading in odom', unit='rad', low=-math.pi,
                                   high=math.pi)
    noise_seed: int = parameter(-1, 'seed of the encoder noise; -1 = a different run each '
                                'time', low=-1, high=2 ** 31 - 1)
    publish_clock: bool = parameter(False, 'stamp messages with the simulated time and '
                                    'publish it on /clock')
    lockstep: bool = parameter(False, 'step only once the command answering the last '
                               'odometry arrived (or command_timeout passed): a repeatable '
                               'closed loop')
    real_time_factor: float = parameter(1.0, 'simulated seconds per wall-clock second',
                                        low=0.01, high=1000.0)

    def __post_init__(self):
        """Check the ranges, naming the parameter."""
        check_ranges(self)

    @property
    def start_pose(self) -> Pose2D:
        """Return the pose the robot starts at."""
        return Pose2D(self.initial_x, self.initial_y, self.initial_yaw)

    @property
    def seed(self):
        """Return the plant's noise seed, or None for a different run each time."""
        return None if self.noise_seed < 0 else self.noise_seed

    @property
    def dt_ns(self) -> int:
        """Return the simulated time of one tick in integer ns."""
        return int(round(1e9 / self.update_rate))


@dataclass(frozen=True)
class SimDriveLoopConfig(DriveLoopConfig):
    """The drive loop of the simulated robot: as the robot's, but enabled at start."""

    start_enabled: bool = parameter(True, 'drive from the start; false = wait for '
                                    '~/enable (the real robot starts disabled)')


class SimDriveIO(DriveIO):
    """The plant model behind the same interface as the SPARK MAX bus."""

    def __init__(self, plant: SwervePlant, dt: float):
        """Wrap ``plant``; every write-then-read advances it by ``dt`` seconds."""
        if not dt > 0.0:
            raise ValueError(f'dt must be > 0 s, got {dt}')
        self.plant = plant
        self.dt = dt
        self.enabled = True
        self._written = False

    @property
    def module_count(self) -> int:
        """Return the number of modules."""
        return self.plant.geometry.module_count

    def write(self, targets: Sequence[ModuleTarget]) -> None:
        """Pass the targets to the plant (NaN steer holds; disabled: no drive at all)."""
        if len(targets) != self.module_count:
            raise ValueError(f'expected {self.module_count} targets, got {len(targets)}')
        drive = [t.drive_velocity if self.enabled else 0.0 for t in targets]
        self.plant.command([t.steer_angle for t in targets], drive)
        self._written = True

    def read(self) -> DriveInputs:
        """Advance the plant by dt if a write came since the last read; return its encoders."""
        if self._written:
            self.plant.step(self.dt)
            self._written = False
        steer, steer_rate, wheel_angle, wheel_rate = self.plant.encoder_readings()
        modules = tuple(ModuleMeasurement(float(steer[i]), float(steer_rate[i]),
                                          float(wheel_angle[i]), float(wheel_rate[i]))
                        for i in range(self.module_count))
        plant = self.plant
        device = DeviceStatus('plant', OK, 'simulated', (
            ('sim_time', plant.time), ('x', plant.pose.x), ('y', plant.pose.y),
            ('yaw', plant.pose.theta), ('scrub', plant.scrub)), 'simulation')
        return DriveInputs(modules, (device,), True,
                           (plant.pose, tuple(plant.body_twist), plant.scrub))

    def set_enabled(self, enabled: bool) -> None:
        """Disabled, every drive gets zero (the plant's lag still slows it, as a robot's)."""
        self.enabled = enabled

    def describe(self) -> str:
        """Return the plant's lags for the start-up log."""
        c = self.plant.config
        return (f'{self.module_count} simulated modules; lags: steer '
                f'{c.steer_time_constant:g} s, drive {c.drive_time_constant:g} s, steer rate '
                f'{c.max_steer_rate:g} rad/s')
