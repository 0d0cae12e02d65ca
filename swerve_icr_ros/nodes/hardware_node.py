"""
The ``swerve_hardware`` node: the real robot's SPARK MAX controllers over CAN.

A thin adapter over :class:`~swerve_icr_ros.spark.drive_io.SparkDriveIO` (heartbeat,
configuration, setpoints, feedback, device health) and
:class:`~swerve_icr_ros.core.odometry.WheelOdometry`. At start it opens the bus with python-can
(``can_interface``, ``can_channel``), checks every SPARK's firmware, writes and verifies its
configuration and enables its status frames; any failure ends the node (exit code 1) with
the device and the parameter named.

The ``module_commands`` callback only stores the targets; a timer on the steady clock at
``update_rate`` writes them (zero drive, steer held once they are older than
``command_timeout``), reads the encoders, and publishes ``joint_states`` and wheel odometry
on ``odom``. ``/diagnostics`` carries one status per SPARK (bus voltage, current,
temperature, faults, age of the last frame) and one for the bus (counters, load estimate).
A silent or faulted SPARK stops every drive until it is back (SparkDriveIO does that). A
SPARK that resets (brown-out, breaker, power glitch) loses its configuration: SparkDriveIO
notices, keeps every drive stopped, re-runs that SPARK's start-up sequence in the background
and lets driving resume once it is configured again; the events go to this node's log, the
SPARK's diagnostics say 'reconfiguring' meanwhile and count the reconfigurations.

On SIGINT/SIGTERM the node zeroes every setpoint, then stops the heartbeat, so that every
SPARK disables itself, and exits 0.
"""

import math
from typing import Optional

import can
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState

from swerve_icr_ros.core.odometry import WheelOdometry
from swerve_icr_ros.nodes.ros_common import (
    declare, declare_geometry, declare_odometry_frames, diagnostic_status, ERROR,
    joint_state_message, ModuleCommandInput, odometry_message, OK, run_node, WARN)
from swerve_icr_ros.spark.drive_io import (PidGains, SparkDriveConfig, SparkDriveIO,
                                           SparkModule, StatusPeriods)
from swerve_icr_ros.spark.protocol import MAX_DEVICE_ID

#: Seconds between /diagnostics messages.
DIAGNOSTICS_PERIOD = 1.0


class HardwareNode(Node):
    """The SPARK MAX drive of the robot: commands in, joint states and odometry out."""

    def __init__(self, **kwargs):
        """
        Declare and validate the parameters, open the bus and start every SPARK.

        Raises ValueError naming a bad parameter, and SparkStartupError (a RuntimeError)
        naming a device that is missing, too old or refuses its configuration.
        """
        super().__init__('swerve_hardware', **kwargs)
        self.geometry = declare_geometry(self)
        n = self.geometry.module_count
        self.odom_frame, self.base_frame = declare_odometry_frames(self)
        interface = declare(self, 'can_interface', 'socketcan',
                            'python-can interface (socketcan, virtual, pcan, slcan, ...)',
                            read_only=True)
        channel = declare(self, 'can_channel', 'can0', 'CAN channel, e.g. can0 or vcan0',
                          read_only=True)
        bitrate = declare(self, 'can_bitrate', 1000000,
                          'bus bitrate (bit/s); for adapters that take one, and for the '
                          'bus-load estimate (SocketCAN sets it with ip link)',
                          low=10000, high=1000000, read_only=True)
        rate = declare(self, 'update_rate', 50.0,
                       'setpoints, joint_states and odom per second', low=1.0, high=200.0,
                       read_only=True)
        self.command_timeout = declare(
            self, 'command_timeout', 0.2,
            'module_commands older than this (s) -> zero drive, steer held', low=1e-3,
            high=60.0, read_only=True)
        modules = self._declare_modules(n)
        config = self._declare_config(rate, bitrate)

        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._bus_name = f'{interface}:{channel}'
        self.io: Optional[SparkDriveIO] = None
        self.bus: Optional[can.BusABC] = None
        try:
            self.bus = can.Bus(interface=interface, channel=channel, bitrate=bitrate)
        except (can.CanError, OSError, ValueError, ImportError) as error:
            raise RuntimeError(f'cannot open CAN bus {interface}:{channel}: {error} (is the '
                               'interface up? see the README, "Real set-up")') from error
        try:
            self.io = SparkDriveIO(self.bus, modules, config, logger=self.get_logger())
            self.io.start()
            self._wire(rate)
        except BaseException:
            # Whatever stops the start (a device, a signal), the SPARKs end up disabled.
            self._close_hardware()
            raise
        self.get_logger().info(
            f'{2 * n} SPARK MAX on {interface}:{channel} configured and running ('
            + ', '.join(f'{name} {version}' for name, version in self.io.firmware())
            + f'); bus load estimate: {self.io.bus_load()}')

    def _wire(self, rate: float) -> None:
        """Create the odometry, the state the callbacks share, the topics and the timer."""
        self.odometry = WheelOdometry(self.geometry)
        self._healthy = True
        self._odometry_skipped = 0
        self._last_diagnostics_ns = 0
        self.joint_pub = self.create_publisher(JointState, 'joint_states', 10)
        self.odom_pub = self.create_publisher(Odometry, 'odom', 10)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.commands = ModuleCommandInput(self, self.geometry, self.command_timeout,
                                           self.steady)
        self.create_timer(1.0 / rate, self._on_tick, clock=self.steady)

    def _declare_modules(self, n: int) -> list:
        """Declare the per-module CAN ids and conventions; return a SparkModule per module."""
        drive_ids = declare(self, 'drive_can_ids', list(range(1, 2 * n, 2)),
                            "CAN id of each module's drive SPARK, in module order",
                            read_only=True)
        steer_ids = declare(self, 'steer_can_ids', list(range(2, 2 * n + 1, 2)),
                            "CAN id of each module's steer SPARK, in module order",
                            read_only=True)
        offsets = declare(self, 'steer_offsets', [0.0] * n,
                          'absolute steer sensor reading (rad, 0..2 pi) when the module '
                          'points forward, per module', read_only=True)
        drive_inverted = declare(self, 'drive_inverted', [False] * n,
                                 'per module: the drive SPARK turns backwards for a '
                                 'positive wheel speed', read_only=True)
        steer_inverted = declare(self, 'steer_inverted', [False] * n,
                                 'per module: the steer sensor grows clockwise seen from '
                                 'above', read_only=True)
        for name, values in (('drive_can_ids', drive_ids), ('steer_can_ids', steer_ids),
                             ('steer_offsets', offsets), ('drive_inverted', drive_inverted),
                             ('steer_inverted', steer_inverted)):
            if len(values) != n:
                raise ValueError(f'parameter {name} needs {n} entries (one per module), '
                                 f'got {len(values)}')
        ids = list(drive_ids) + list(steer_ids)
        for can_id in ids:
            if not 0 <= can_id <= MAX_DEVICE_ID:
                raise ValueError(f'CAN id {can_id} is outside 0..{MAX_DEVICE_ID}')
        if len(set(ids)) != len(ids):
            raise ValueError(f'drive_can_ids and steer_can_ids must all differ, got {ids}')
        for offset in offsets:
            if not math.isfinite(offset):
                raise ValueError(f'steer_offsets must be finite, got {list(offsets)}')
        return [SparkModule(name=self.geometry.names[i], drive_id=drive_ids[i],
                            steer_id=steer_ids[i], steer_offset=offsets[i] % (2 * math.pi),
                            drive_inverted=drive_inverted[i],
                            steer_inverted=steer_inverted[i])
                for i in range(n)]

    def _declare_config(self, rate: float, bitrate: int) -> SparkDriveConfig:
        """Declare gear ratios, encoders, gains and timing; return the SparkDriveConfig."""
        defaults = SparkDriveConfig()

        def ro(name, default, description, low=None, high=None):
            return declare(self, name, default, description, low=low, high=high,
                           read_only=True)

        periods = ro('status_periods', [20, 100, 20, 20],
                     'STATUS_0..3 periods (ms): output/current, faults, encoder, analog')
        if len(periods) != 4 or not all(1 <= p <= 65535 for p in periods):
            raise ValueError(f'parameter status_periods needs 4 periods in 1..65535 ms, '
                             f'got {list(periods)}')
        config = SparkDriveConfig(
            drive_gear_ratio=ro('drive_gear_ratio', defaults.drive_gear_ratio,
                                'drive encoder revolutions per wheel revolution',
                                1e-3, 1e4),
            steer_gear_ratio=ro('steer_gear_ratio', defaults.steer_gear_ratio,
                                'steer encoder (PG71 motor) revolutions per steering-axis '
                                'revolution', 1e-3, 1e5),
            drive_encoder_counts=ro('drive_encoder_counts', defaults.drive_encoder_counts,
                                    'drive encoder counts per revolution (4 x CPR)', 1,
                                    1000000),
            steer_encoder_counts=ro('steer_encoder_counts', defaults.steer_encoder_counts,
                                    'steer encoder counts per revolution (PG71: 28)', 1,
                                    1000000),
            steer_analog_full_scale=ro('steer_analog_full_scale',
                                       defaults.steer_analog_full_scale,
                                       'absolute steer sensor volts for one turn', 0.1, 5.0),
            drive_gains=PidGains(
                p=ro('drive_kp', defaults.drive_gains.p, 'drive velocity P (duty per rad/s)',
                     0.0, 100.0),
                i=ro('drive_ki', defaults.drive_gains.i, 'drive velocity I', 0.0, 100.0),
                d=ro('drive_kd', defaults.drive_gains.d, 'drive velocity D', 0.0, 100.0),
                f=ro('drive_kf', defaults.drive_gains.f,
                     'drive velocity feed-forward (duty per rad/s; 1 / free wheel speed)',
                     0.0, 100.0)),
            steer_gains=PidGains(
                p=ro('steer_kp', defaults.steer_gains.p, 'steer position P (duty per rad)',
                     0.0, 100.0),
                i=ro('steer_ki', defaults.steer_gains.i, 'steer position I', 0.0, 100.0),
                d=ro('steer_kd', defaults.steer_gains.d, 'steer position D', 0.0, 100.0)),
            status_periods=StatusPeriods(*periods),
            heartbeat_period=ro('heartbeat_period', defaults.heartbeat_period,
                                'seconds between heartbeats (the SPARKs disable 0.1 s '
                                'after the last)', 0.005, 0.05),
            write_timeout=ro('write_timeout', defaults.write_timeout,
                             'the heartbeat stops when setpoints stall this long (s)',
                             0.02, 1.0),
            status_timeout=ro('status_timeout', defaults.status_timeout,
                              'a SPARK silent this long (s) is in error: every drive stops',
                              0.01, 10.0),
            write_rate=rate,
            bitrate=bitrate)
        if config.status_timeout < max(periods[0], periods[2], periods[3]) / 1000.0:
            raise ValueError('parameter status_timeout must exceed the STATUS_0/2/3 periods')
        return config

    def _on_tick(self) -> None:
        """Send the fresh targets (or stop), then publish what the encoders read."""
        now = self.steady.now().nanoseconds
        targets = self.commands.targets(now)
        fresh = self.commands.fresh
        self.io.write(targets)
        self._report_health()
        measurements = self.io.read()
        stamp = self.get_clock().now().to_msg()
        self.joint_pub.publish(joint_state_message(self.geometry, stamp, measurements))
        usable = all(math.isfinite(v) for m in measurements
                     for v in (m.steer_angle, m.drive_position, m.drive_velocity))
        if usable:
            self.odometry.update([m.steer_angle for m in measurements],
                                 [m.drive_position for m in measurements],
                                 [m.drive_velocity for m in measurements])
            self.odom_pub.publish(odometry_message(stamp, self.odometry.pose,
                                                   self.odometry.body_twist,
                                                   self.odom_frame, self.base_frame))
        else:
            # Keep the last wheel angles: the next good sample carries the whole motion.
            self._odometry_skipped += 1
        if now - self._last_diagnostics_ns >= DIAGNOSTICS_PERIOD * 1e9:
            self._publish_diagnostics(now, fresh)

    def _report_health(self) -> None:
        """Log once when a SPARK goes bad (naming it) and once when all are back."""
        healthy = self.io.healthy()
        if healthy != self._healthy:
            self._healthy = healthy
            if healthy:
                self.get_logger().info('every SPARK is back: driving resumes')
            else:
                problems = [s.message for s in self.io.status() if s.level == ERROR]
                self.get_logger().error('; '.join(problems) + ': every drive stopped')
            self._last_diagnostics_ns = 0  # publish the change now

    def _publish_diagnostics(self, now: int, fresh: bool) -> None:
        """Publish one status per SPARK and the bus, and the node's own."""
        self._last_diagnostics_ns = now
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        prefix = self.get_name()
        for status in self.io.status():
            values = dict(status.values)
            hardware_id = (f'{self._bus_name} SPARK MAX {values["can_id"]}'
                           if 'can_id' in values else self._bus_name)
            array.status.append(diagnostic_status(
                f'{prefix}: {status.name}', hardware_id, status.level, status.message,
                values))
        if not self._healthy:
            level, message = (ERROR, 'a SPARK is silent, faulted or reconfiguring: every '
                              'drive stopped')
        elif not fresh:
            level, message = WARN, 'no fresh module_commands: drive stopped'
        else:
            level, message = OK, 'driving'
        array.status.append(diagnostic_status(
            f'{prefix}: node', prefix, level, message, {
                'rejected_commands': self.commands.rejected,
                'odometry_skipped': self._odometry_skipped,
                'x': self.odometry.pose.x, 'y': self.odometry.pose.y,
                'yaw': self.odometry.pose.theta}))
        self.diagnostics_pub.publish(array)

    def _close_hardware(self) -> None:
        """Zero the setpoints, stop the heartbeat (the SPARKs disable), release the bus."""
        if self.io is not None:
            self.io.close()
            self.io = None
        if self.bus is not None:
            self.bus.shutdown()
            self.bus = None

    def destroy_node(self):
        """Stop the hardware safely, then destroy the node."""
        self._close_hardware()
        return super().destroy_node()


def main(args=None):
    """Run the swerve_hardware node until SIGINT/SIGTERM (exit 0; 1 if it cannot start)."""
    raise SystemExit(run_node(HardwareNode, args))


if __name__ == '__main__':
    main()
