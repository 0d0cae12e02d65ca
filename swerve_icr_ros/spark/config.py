"""
The SPARK drive's configuration: parameter tables, per-module ids, and the parameter writes.

Three frozen dataclasses whose fields are the ROS parameters of the ``swerve_hardware`` node
(declared from them, see :mod:`swerve_icr_ros.core.parameters`): :class:`CanBusConfig` (the
bus), :class:`SparkModulesConfig` (per-module lists, turned into one :class:`SparkModule`
per module by :meth:`SparkModulesConfig.modules`) and :class:`SparkDriveConfig` (the
constants every module shares). Each validates itself in ``__post_init__``, naming the
parameter. :mod:`~swerve_icr_ros.spark.parameter_writes` turns a :class:`SparkDriveConfig`
into the verified parameter writes of one device.

"""

import dataclasses
from dataclasses import dataclass
import math
from typing import List, Sequence

from swerve_icr_ros.core.parameters import check_ranges, parameter
from swerve_icr_ros.spark.protocol import MAX_DEVICE_ID

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class CanBusConfig:
    """The CAN bus the SPARKs are on."""

    can_interface: str = parameter(
        'socketcan', 'python-can interface (socketcan, virtual, pcan, slcan, ...)')
    can_channel: str = parameter('can0', 'CAN channel, e.g. can0 or vcan0')
    can_bitrate: int = parameter(
        1000000, 'bus bitrate; for adapters that take one, and for the bus-load estimate '
        '(SocketCAN sets it with ip link)', unit='bit/s', low=10000, high=1000000)

    def __post_init__(self):
        """Check the ranges."""
        check_ranges(self)

    @property
    def name(self) -> str:
        """Return ``interface:channel``, the bus part of every hardware id."""
        return f'{self.can_interface}:{self.can_channel}'


@dataclass(frozen=True)
class SparkModule:
    """CAN ids and conventions of one module."""

    name: str
    drive_id: int
    steer_id: int
    steer_offset: float = 0.0  # rad in [0, 2 pi): sensor reading with the wheel forward
    drive_inverted: bool = False
    steer_inverted: bool = False


@dataclass(frozen=True)
class SparkModulesConfig:
    """
    Per-module lists, in module order (``module_names``).

    The defaults are for four modules; :meth:`modules` derives them for another count
    (drive ids 1, 3, 5, ..., steer ids 2, 4, 6, ..., offsets 0, not inverted) as long as
    every list still has its default, and otherwise rejects a list of the wrong length.
    """

    drive_can_ids: tuple = parameter(
        [1, 3, 5, 7], "CAN id of each module's drive SPARK, in module order",
        low=1, high=MAX_DEVICE_ID)
    steer_can_ids: tuple = parameter(
        [2, 4, 6, 8], "CAN id of each module's steer SPARK, in module order",
        low=1, high=MAX_DEVICE_ID)
    steer_offsets: tuple = parameter(
        [0.0, 0.0, 0.0, 0.0], 'absolute steer sensor reading when the module points '
        'forward, per module', unit='rad')
    drive_inverted: tuple = parameter(
        [False, False, False, False],
        'per module: the drive SPARK turns backwards for a positive wheel speed')
    steer_inverted: tuple = parameter(
        [False, False, False, False],
        'per module: the steer sensor grows clockwise seen from above')

    def __post_init__(self):
        """Check ranges (ids 1..62, finite offsets) and that the ids all differ."""
        check_ranges(self)
        ids = list(self.drive_can_ids) + list(self.steer_can_ids)
        if len(set(ids)) != len(ids):
            raise ValueError('parameters drive_can_ids and steer_can_ids must all differ, '
                             f'got {ids}')

    def modules(self, names: Sequence[str]) -> List[SparkModule]:
        """Return a :class:`SparkModule` per name; raise ValueError naming a bad list."""
        n = len(names)
        derived = {'drive_can_ids': tuple(range(1, 2 * n, 2)),
                   'steer_can_ids': tuple(range(2, 2 * n + 1, 2)),
                   'steer_offsets': (0.0,) * n, 'drive_inverted': (False,) * n,
                   'steer_inverted': (False,) * n}
        lists = {}
        for field in dataclasses.fields(SparkModulesConfig):
            value = tuple(getattr(self, field.name))
            if len(value) != n and value == tuple(field.default_factory()):
                value = derived[field.name]
            if len(value) != n:
                raise ValueError(f'parameter {field.name} needs {n} entries (one per '
                                 f'module), got {len(value)}')
            lists[field.name] = value
        checked = SparkModulesConfig(**lists)  # the id checks again, on the derived lists
        return [SparkModule(name=name, drive_id=checked.drive_can_ids[i],
                            steer_id=checked.steer_can_ids[i],
                            steer_offset=checked.steer_offsets[i] % TWO_PI,
                            drive_inverted=bool(checked.drive_inverted[i]),
                            steer_inverted=bool(checked.steer_inverted[i]))
                for i, name in enumerate(names)]


@dataclass(frozen=True)
class PidGains:
    """PID slot 0 of a SPARK, in the device's (converted) units, output in duty cycle."""

    p: float
    i: float = 0.0
    d: float = 0.0
    f: float = 0.0


@dataclass(frozen=True)
class SparkDriveConfig:
    """
    Hardware constants shared by every module, and the timing of the IO.

    Gear ratios are encoder revolutions per wheel (drive) or steering-axis (steer)
    revolution; encoder counts are per encoder revolution, every edge of A and B. The
    fields after ``plausibility_margin`` are not ROS parameters.
    """

    drive_gear_ratio: float = parameter(
        8.0, 'drive encoder revolutions per wheel revolution', low=1e-3, high=1e4)
    steer_gear_ratio: float = parameter(
        71.0, 'steer encoder (gearmotor motor) revolutions per steering-axis revolution',
        low=1e-3, high=1e5)
    drive_encoder_counts: int = parameter(
        1440, 'drive encoder counts per revolution (4 x CPR)', low=1, high=1000000)
    steer_encoder_counts: int = parameter(
        28, 'steer encoder counts per revolution (PG71 hall: 28)', low=1, high=1000000)
    steer_analog_full_scale: float = parameter(
        3.3, 'absolute steer sensor volts for one turn', unit='V', low=0.1, high=5.0)
    drive_motor_free_speed: float = parameter(
        5330.0, 'drive motor free speed (CIM: 5330)', unit='rpm', low=1.0, high=30000.0)
    steer_motor_free_speed: float = parameter(
        5330.0, 'steer motor free speed (PG71 motor: about 5300)', unit='rpm', low=1.0,
        high=30000.0)
    drive_kp: float = parameter(0.01, 'drive velocity P (duty per rad/s)', low=0.0, high=100.0)
    drive_ki: float = parameter(0.0, 'drive velocity I', low=0.0, high=100.0)
    drive_kd: float = parameter(0.0, 'drive velocity D', low=0.0, high=100.0)
    drive_kf: float = parameter(
        0.015, 'drive velocity feed-forward (duty per rad/s; 1 / free wheel speed)',
        low=0.0, high=100.0)
    steer_kp: float = parameter(1.0, 'steer position P (duty per rad)', low=0.0, high=100.0)
    steer_ki: float = parameter(0.0, 'steer position I', low=0.0, high=100.0)
    steer_kd: float = parameter(0.0, 'steer position D', low=0.0, high=100.0)
    drive_current_limit: int = parameter(
        40, 'drive SPARK current limit (smart limit and secondary chop limit)', unit='A',
        low=1, high=80)
    steer_current_limit: int = parameter(
        20, 'steer SPARK current limit (smart limit and secondary chop limit)', unit='A',
        low=1, high=80)
    drive_ramp_time: float = parameter(
        0.0, 'closed-loop ramp of the drive SPARKs: seconds from 0 to full output; 0 = off',
        unit='s', low=0.0, high=10.0)
    status_periods: tuple = parameter(
        [20, 100, 20, 20], 'STATUS_0..3 periods: output/current, faults, encoder, analog',
        unit='ms', low=1, high=65535)
    heartbeat_period: float = parameter(
        0.02, 'seconds between heartbeats (the SPARKs disable 0.1 s after the last)',
        unit='s', low=0.005, high=0.05)
    write_timeout: float = parameter(
        0.1, 'the heartbeat stops when setpoints stall this long', unit='s', low=0.02,
        high=1.0)
    status_timeout: float = parameter(
        0.2, 'a SPARK silent this long is in error: every drive stops', unit='s',
        low=0.01, high=10.0)
    plausibility_margin: float = parameter(
        1.5, 'a status implying a speed above the free speed times this marks the device '
        'faulted', low=1.0, high=10.0)
    response_timeout: float = 0.1  # s per request attempt
    reconfigure_retry: float = 1.0  # s between reconfiguration attempts of a reset device
    unique_id_wait: float = 2.1  # s to listen for UNIQUE_ID_BROADCAST (1..2 s period) at start

    def __post_init__(self):
        """Check every range, and that the status timeout exceeds the needed periods."""
        check_ranges(self)
        if len(self.status_periods) != 4:
            raise ValueError('parameter status_periods needs 4 periods (STATUS_0..3), got '
                             f'{list(self.status_periods)}')
        periods = self.status_periods
        if self.status_timeout <= max(periods[0], periods[2], periods[3]) / 1000.0:
            raise ValueError('parameter status_timeout must exceed the STATUS_0/2/3 periods')
        for name in ('response_timeout', 'reconfigure_retry', 'unique_id_wait'):
            if not getattr(self, name) > 0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')

    @property
    def drive_gains(self) -> PidGains:
        """Return the drive velocity loop's gains."""
        return PidGains(self.drive_kp, self.drive_ki, self.drive_kd, self.drive_kf)

    @property
    def steer_gains(self) -> PidGains:
        """Return the steer position loop's gains."""
        return PidGains(self.steer_kp, self.steer_ki, self.steer_kd)

    @property
    def drive_free_speed(self) -> float:
        """Return the wheel's free speed in rad/s: motor rpm * 2 pi / 60 / drive ratio."""
        return self.drive_motor_free_speed * TWO_PI / 60.0 / self.drive_gear_ratio

    @property
    def steer_free_speed(self) -> float:
        """Return the steering axis' free speed in rad/s: motor rpm * 2 pi / 60 / ratio."""
        return self.steer_motor_free_speed * TWO_PI / 60.0 / self.steer_gear_ratio
