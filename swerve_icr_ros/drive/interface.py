"""
One IO interface for the drive hardware, with a real and a simulated implementation.

The control code and the ROS adapters talk to a :class:`DriveIO` and never know whether it is
the SPARK MAX bus (:mod:`swerve_icr_ros.spark.drive_io`) or the plant model
(:class:`swerve_icr_ros.drive.sim_io.SimDriveIO`). This is the AdvantageKit pattern: inputs are
read as plain data, outputs are written as plain data.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass
import math
from typing import Optional, Sequence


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
    (NaN where the device does not report one).
    """

    steer_angle: float
    steer_velocity: float
    drive_position: float
    drive_velocity: float
    drive_current: float = math.nan
    steer_current: float = math.nan


@dataclass(frozen=True)
class DeviceStatus:
    """
    Health of one device behind the IO, for diagnostics.

    ``level`` uses diagnostic_msgs' numbers: 0 OK, 1 WARN, 2 ERROR, 3 STALE.
    """

    name: str
    level: int
    message: str
    values: tuple = ()


class DriveIO(ABC):
    """The drive hardware of a swerve robot, one module per entry, in config order."""

    @abstractmethod
    def write(self, targets: Sequence[ModuleTarget]) -> None:
        """Send one target per module."""

    @abstractmethod
    def read(self) -> list:
        """Return the latest :class:`ModuleMeasurement` of every module."""

    def stop(self) -> None:
        """Zero every drive and hold every steer angle (the safe state)."""
        self.write([ModuleTarget.stop()] * self.module_count)

    @property
    @abstractmethod
    def module_count(self) -> int:
        """Return the number of modules."""

    def status(self) -> list:
        """Return a :class:`DeviceStatus` per device; an ideal device has nothing to report."""
        return []

    def close(self) -> None:
        """Release the hardware; after this the robot must be stopped."""


class CommandWatchdog:
    """
    The latest module targets, and the safe stop once they are older than a timeout.

    Real and simulated hardware take commands the same way: a callback stores the newest
    targets with their arrival time, and each cycle asks what to send now, which is the
    stored targets while they are fresh and zero drive with every steer held otherwise.
    Times are integers in ns from any monotonic clock.
    """

    def __init__(self, module_count: int, timeout: float):
        """Start with no command, i.e. stopped; ``timeout`` in s must be > 0."""
        if not timeout > 0.0:
            raise ValueError(f'command timeout must be > 0 s, got {timeout}')
        self.module_count = module_count
        self.timeout_ns = int(timeout * 1e9)
        self.fresh = False
        self.arrival_ns: Optional[int] = None
        self._targets: Optional[list] = None

    def store(self, targets: Sequence[ModuleTarget], now_ns: int) -> None:
        """Keep ``targets`` (one per module) as the command that arrived at ``now_ns``."""
        if len(targets) != self.module_count:
            raise ValueError(f'expected {self.module_count} targets, got {len(targets)}')
        self._targets = list(targets)
        self.arrival_ns = now_ns

    def targets(self, now_ns: int) -> tuple:
        """
        Return (the targets to send at ``now_ns``, the change of freshness or None).

        The change is ``'fresh'`` when commands start arriving, ``'stale'`` when they stop
        (not before the first command ever came), so a node can log each edge once.
        """
        fresh = (self.arrival_ns is not None
                 and now_ns - self.arrival_ns <= self.timeout_ns)
        change = None
        if fresh != self.fresh:
            self.fresh = fresh
            change = 'fresh' if fresh else 'stale'
        if fresh:
            return self._targets, change
        return [ModuleTarget.stop()] * self.module_count, change
