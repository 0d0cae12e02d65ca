"""
The motor-controller backend seam: what the drive IO asks of the bus side, and what it gets.

A backend turns intents (enable these devices, this velocity, that position, write this
parameter) into frames, and decodes what the devices send into immutable
:class:`DeviceFeedback` snapshots. :class:`~swerve_icr_ros.spark.spark_max.SparkMaxBackend`
speaks REV's SPARK MAX protocol on a python-can bus; another family of controllers (or a
recording fake in a test) is a second :class:`MotorControllerBackend` beside it.
:class:`~swerve_icr_ros.spark.drive_io.SparkDriveIO` receives its backend and uses nothing
else of it.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
import math
from typing import Callable, Dict, FrozenSet, Iterable, Optional, Sequence

from swerve_icr_ros.spark.protocol import Parameter


class SparkError(RuntimeError):
    """A SPARK did not answer, or answered with a failure."""


@dataclass(frozen=True)
class FirmwareVersion:
    """Firmware version reported by GET_FIRMWARE_VERSION."""

    major: int
    minor: int
    build: int

    def __str__(self) -> str:
        """Return ``major.minor.build``."""
        return f'{self.major}.{self.minor}.{self.build}'


@dataclass(frozen=True)
class ParameterWrite:
    """One configuration write: parameter and value (typed by the parameter table)."""

    parameter: Parameter
    value: object


@dataclass(frozen=True)
class DeviceFeedback:
    """
    The latest decoded feedback of one device; NaN until the frame first arrives.

    Encoder values are in the units the device's conversion factors make them. ``seen``
    maps a status frame name to the ``time.monotonic()`` of its latest arrival.
    ``heartbeat_locked`` is STATUS_0's PRIMARY_HEARTBEAT_LOCK (the device obeys a roboRIO
    only, until power-cycled); ``unique_ids`` are the distinct UNIQUE_ID_BROADCAST values
    heard under this CAN id (two mean two devices share it). ``implausible`` names why the
    latest rejected status frame was rejected, ``implausible_at`` when; a rejected frame's
    values are NaN, never passed on.
    """

    device: int
    applied_output: float = math.nan
    bus_voltage: float = math.nan
    current: float = math.nan
    temperature: float = math.nan
    heartbeat_locked: bool = False
    active_faults: int = 0
    active_warnings: int = 0
    sticky_faults: int = 0
    sticky_warnings: int = 0
    primary_velocity: float = math.nan
    primary_position: float = math.nan
    analog_voltage: float = math.nan
    analog_velocity: float = math.nan
    analog_position: float = math.nan
    unique_ids: FrozenSet[int] = frozenset()
    implausible: str = ''
    implausible_at: float = -math.inf
    seen: Dict[str, float] = field(default_factory=dict)

    def age(self, frame: str, now: float) -> float:
        """Return seconds since ``frame`` last arrived (inf if never)."""
        seen = self.seen.get(frame)
        return math.inf if seen is None else now - seen


@dataclass
class BusCounters:
    """
    Frame accounting, for diagnostics.

    ``unexpected_errors`` counts exceptions of a kind a bus should never raise (anything
    but a CAN or OS error); ``last_unexpected`` describes the latest.
    """

    sent: int = 0
    send_errors: int = 0
    received: int = 0
    receive_errors: int = 0
    malformed: int = 0
    unknown: int = 0
    implausible: int = 0
    unexpected_errors: int = 0
    last_unexpected: str = ''


#: Judges one decoded status frame: ``(device, frame name, values, previous feedback, now)``
#: -> None if plausible, else the reason.
StatusCheck = Callable[[int, str, dict, DeviceFeedback, float], Optional[str]]


class MotorControllerBackend(ABC):
    """Heartbeat, configuration, setpoints and decoded feedback of a family of devices."""

    @abstractmethod
    def firmware_version(self, device: int) -> Optional[FirmwareVersion]:
        """Ask ``device`` for its firmware version; None if it does not answer."""

    @abstractmethod
    def configure(self, device: int, writes: Sequence[ParameterWrite]) -> None:
        """Write and verify every parameter; raise :class:`SparkError` naming the first."""

    @abstractmethod
    def enable_status_frames(self, device: int, frames: Iterable[int]) -> None:
        """Turn on the listed status frames (numbers) of ``device``; raise on failure."""

    @abstractmethod
    def clear_faults(self, device: int) -> bool:
        """Clear the sticky faults and warnings of ``device``; False if the send failed."""

    @abstractmethod
    def send_heartbeat(self, devices: Iterable[int]) -> bool:
        """
        Enable exactly ``devices`` for one heartbeat period; False if the send failed.

        An empty ``devices`` is the explicit all-zero heartbeat: every device disables.
        Errors of the bus's own kind are counted and give False; any other exception
        propagates (the caller decides what a broken bus means).
        """

    @abstractmethod
    def send_velocity(self, device: int, velocity: float) -> bool:
        """Send a closed-loop velocity setpoint (a finite float); False if the send failed."""

    @abstractmethod
    def send_position(self, device: int, position: float) -> bool:
        """Send a closed-loop position setpoint (a finite float); False if the send failed."""

    @abstractmethod
    def set_status_check(self, check: Optional[StatusCheck]) -> None:
        """Judge every status frame with ``check`` before it is stored (None: no check)."""

    @abstractmethod
    def feedback(self, device: int) -> DeviceFeedback:
        """Return the latest feedback snapshot of ``device``."""

    @abstractmethod
    def counters(self) -> BusCounters:
        """Return a copy of the frame counters."""

    @abstractmethod
    def close(self) -> None:
        """Stop receiving; the bus itself belongs to whoever opened it."""
