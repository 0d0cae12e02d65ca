"""
One IO interface for the drive hardware, with a real and a simulated implementation.

The drive loop (:mod:`swerve_icr_ros.drive.loop`) talks to a :class:`DriveIO` and never
knows whether it is the SPARK MAX bus (:class:`swerve_icr_ros.spark.drive_io.SparkDriveIO`)
or the plant model (:class:`swerve_icr_ros.drive.sim_io.SimDriveIO`). This is the
AdvantageKit pattern: outputs are written as plain data, and inputs are read as plain data
that carry their own health (:class:`DriveInputs`), so nothing asks an implementation for a
method the other does not have.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass
import math
from typing import Optional, Sequence

from swerve_icr_ros.core.se2 import Pose2D

#: Device health levels, with diagnostic_msgs' numbers.
OK, WARN, ERROR, STALE = 0, 1, 2, 3


@dataclass(frozen=True)
class ModuleTarget:
    """
    What one module is asked to do.

    ``steer_angle`` is in rad in base_link, or NaN to hold the current angle;
    ``drive_velocity`` is the signed wheel speed in rad/s.
    """

    steer_angle: float
    drive_velocity: float

    @staticmethod
    def stop() -> 'ModuleTarget':
        """Zero drive, steer held where it is."""
        return ModuleTarget(steer_angle=math.nan, drive_velocity=0.0)


@dataclass(frozen=True)
class ModuleMeasurement:
    """
    What one module reports.

    Angles in rad (steer in base_link), rates in rad/s, wheel angle in rad, currents in A
    (NaN where the device does not report one). ``connected`` is false when the module's
    devices did not report fresh, plausible values; its numbers are then NaN.
    """

    steer_angle: float
    steer_velocity: float
    drive_position: float
    drive_velocity: float
    drive_current: float = math.nan
    steer_current: float = math.nan
    connected: bool = True

    @property
    def usable(self) -> bool:
        """Whether odometry can use this measurement (connected, finite angles and rate)."""
        return self.connected and all(math.isfinite(v) for v in (
            self.steer_angle, self.drive_position, self.drive_velocity))


@dataclass(frozen=True)
class DeviceStatus:
    """
    Health of one device behind the IO, for diagnostics.

    ``level`` uses diagnostic_msgs' numbers (:data:`OK`, :data:`WARN`, :data:`ERROR`,
    :data:`STALE`); ``values`` are (key, value) pairs; ``hardware_id`` names the physical
    device (for example the bus and CAN id).
    """

    name: str
    level: int
    message: str
    values: tuple = ()
    hardware_id: str = ''


@dataclass(frozen=True)
class DriveInputs:
    """
    One reading of the whole drive: a measurement per module and the health of each device.

    ``ready`` is true when every device may drive (connected, configured, no fault); while
    it is false the drive loop holds zero drive. ``ground_truth`` is the true pose and body
    twist where the IO knows them (the simulation), else None.
    """

    modules: tuple
    devices: tuple = ()
    ready: bool = True
    ground_truth: Optional[tuple] = None

    def problems(self) -> list:
        """Return the messages of the devices in ERROR."""
        return [d.message for d in self.devices if d.level >= ERROR]


class DriveIO(ABC):
    """The drive hardware of a swerve robot, one module per entry, in config order."""

    @property
    @abstractmethod
    def module_count(self) -> int:
        """Return the number of modules."""

    def start(self) -> None:
        """Bring the hardware up (check, configure); raise RuntimeError naming what failed."""

    @abstractmethod
    def write(self, targets: Sequence[ModuleTarget]) -> None:
        """Send one target per module."""

    @abstractmethod
    def read(self) -> DriveInputs:
        """Return the latest measurements and device health."""

    def set_enabled(self, enabled: bool) -> None:
        """Enable or disable the actuators (disabled: they must not move at all)."""

    def describe(self) -> str:
        """Return a one-line summary for the start-up log."""
        return f'{self.module_count} modules'

    def stop(self) -> None:
        """Zero every drive and hold every steer angle (the safe state)."""
        self.write([ModuleTarget.stop()] * self.module_count)

    def close(self) -> None:
        """Release the hardware; after this the robot must be stopped."""


def start_pose_of(inputs: DriveInputs) -> Optional[Pose2D]:
    """Return the true pose in ``inputs`` if it has one."""
    return inputs.ground_truth[0] if inputs.ground_truth is not None else None
