"""
The ``swerve_sim_hardware`` node: the plant model behind the hardware node's topics.

A thin adapter over :class:`~swerve_icr_ros.drive.sim_io.SimDriveIO` (the plant) and
:class:`~swerve_icr_ros.core.odometry.WheelOdometry`. The ``module_commands`` callback only stores
the targets; a timer on the steady clock steps the plant by a fixed dt = 1/update_rate per
tick and publishes ``joint_states``, wheel odometry on ``odom`` (from the simulated encoders,
as the real hardware computes it) and the true pose on ``sim/ground_truth``. Simulated time
is ticks x dt whatever the machine's load.

Like the real hardware, a ``module_commands`` message older than ``command_timeout`` stops
the drive (steer held). With ``publish_clock`` every message is stamped with the simulated
time, which is also published on ``/clock``; with ``lockstep`` a tick waits until the
command answering the last odometry (same header stamp) has arrived, so a closed loop
through the controller is exactly repeatable.
"""

import math

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import JointState

from swerve_icr_ros.core.odometry import WheelOdometry
from swerve_icr_ros.core.plant import PlantConfig, SwervePlant
from swerve_icr_ros.core.se2 import Pose2D
from swerve_icr_ros.drive.sim_io import SimDriveIO
from swerve_icr_ros.nodes.ros_common import (
    declare, declare_geometry, declare_odometry_frames, diagnostic_status,
    joint_state_message, ModuleCommandInput, odometry_message, OK, run_node, WARN)

#: Seconds between /diagnostics messages.
DIAGNOSTICS_PERIOD = 1.0


class SimHardwareNode(Node):
    """Simulated swerve hardware: commands in, encoders, odometry and ground truth out."""

    def __init__(self, **kwargs):
        """
        Declare and validate the parameters, build the plant and start the tick timer.

        Raises ValueError naming the parameter when one is out of range.
        """
        super().__init__('swerve_sim_hardware', **kwargs)
        self.geometry = declare_geometry(self)
        rate = declare(self, 'update_rate', 100.0,
                       'plant steps per second; each tick advances the plant by 1/rate s',
                       low=1.0, high=10000.0, read_only=True)
        seed = declare(self, 'noise_seed', -1,
                       'seed of the encoder noise; -1 = a different run each time',
                       low=-1, high=2 ** 31 - 1, read_only=True)
        config = PlantConfig(
            steer_time_constant=declare(
                self, 'steer_time_constant', 0.05,
                'steer first-order lag (s); 0 = the command is reached at once', low=0.0,
                high=10.0, read_only=True),
            max_steer_rate=declare(
                self, 'max_steer_rate', 6.0, 'steer rate limit (rad/s); 0 = unlimited',
                low=0.0, high=1000.0, read_only=True),
            drive_time_constant=declare(
                self, 'drive_time_constant', 0.1,
                'drive first-order lag (s); 0 = the command is reached at once', low=0.0,
                high=10.0, read_only=True),
            steer_noise_std=declare(
                self, 'steer_noise_std', 0.0, 'steer encoder noise std (rad)', low=0.0,
                high=1.0, read_only=True),
            drive_noise_std=declare(
                self, 'drive_noise_std', 0.0, 'wheel rate encoder noise std (rad/s)',
                low=0.0, high=100.0, read_only=True),
            seed=None if seed < 0 else seed)
        start = Pose2D(
            declare(self, 'initial_x', 0.0, 'start x in odom (m)', low=-1e6, high=1e6,
                    read_only=True),
            declare(self, 'initial_y', 0.0, 'start y in odom (m)', low=-1e6, high=1e6,
                    read_only=True),
            declare(self, 'initial_yaw', 0.0, 'start heading in odom (rad)', low=-math.pi,
                    high=math.pi, read_only=True))
        self.odom_frame, self.base_frame = declare_odometry_frames(self)
        self.command_timeout = declare(
            self, 'command_timeout', 0.2,
            'module_commands older than this (s) -> zero drive, steer held', low=1e-3,
            high=60.0, read_only=True)
        self.publish_clock = declare(
            self, 'publish_clock', False,
            'stamp messages with the simulated time and publish it on /clock',
            read_only=True)
        self.lockstep = declare(
            self, 'lockstep', False,
            'step only once the command answering the last odometry arrived (or '
            'command_timeout passed): a repeatable closed loop', read_only=True)
        real_time_factor = declare(
            self, 'real_time_factor', 1.0,
            'simulated seconds per wall-clock second (ticks come this much faster)',
            low=0.01, high=1000.0, read_only=True)

        self.dt_ns = int(round(1e9 / rate))
        self.io = SimDriveIO(SwervePlant(self.geometry, config, start))
        self.odometry = WheelOdometry(self.geometry, start)
        self._update_odometry()   # the first update only takes the wheel angles
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.ticks = 0
        self._odom_stamp = None
        self._odom_ns = 0
        self._last_diagnostics_ns = 0

        self.joint_pub = self.create_publisher(JointState, 'joint_states', 10)
        self.odom_pub = self.create_publisher(Odometry, 'odom', 10)
        self.truth_pub = self.create_publisher(Odometry, 'sim/ground_truth', 10)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.clock_pub = (self.create_publisher(ClockMessage, '/clock', 10)
                          if self.publish_clock else None)
        self.commands = ModuleCommandInput(self, self.geometry, self.command_timeout,
                                           self.steady)
        self.create_timer(self.dt_ns * 1e-9 / real_time_factor, self._on_tick,
                          clock=self.steady)
        self.get_logger().info(
            f'simulating {self.geometry.module_count} modules at {rate:g} Hz from '
            f'({start.x:g}, {start.y:g}, {start.theta:g}); lags: steer '
            f'{config.steer_time_constant:g} s, drive {config.drive_time_constant:g} s, '
            f'steer rate {config.max_steer_rate:g} rad/s'
            f'{", lockstep" if self.lockstep else ""}')

    def _on_tick(self) -> None:
        """Step the plant by dt with the latest fresh command, then publish what it reads."""
        now = self.steady.now().nanoseconds
        if (self.lockstep and self._odom_stamp is not None
                and self.commands.last_stamp != self._odom_stamp
                and now - self._odom_ns < self.commands.watchdog.timeout_ns):
            return  # wait for the controller's answer to the last odometry
        self.io.write(self.commands.targets(now))
        fresh = self.commands.fresh
        self.io.step(self.dt_ns * 1e-9)
        self.ticks += 1
        measurements = self._update_odometry()
        stamp = (Time(nanoseconds=self.ticks * self.dt_ns).to_msg() if self.publish_clock
                 else self.get_clock().now().to_msg())
        if self.clock_pub is not None:
            self.clock_pub.publish(ClockMessage(clock=stamp))
        plant = self.io.plant
        self.joint_pub.publish(joint_state_message(self.geometry, stamp, measurements))
        self.truth_pub.publish(odometry_message(stamp, plant.pose, plant.body_twist,
                                                self.odom_frame, self.base_frame))
        self._odom_stamp, self._odom_ns = stamp, self.steady.now().nanoseconds
        self.odom_pub.publish(odometry_message(stamp, self.odometry.pose,
                                               self.odometry.body_twist, self.odom_frame,
                                               self.base_frame))
        if now - self._last_diagnostics_ns >= DIAGNOSTICS_PERIOD * 1e9:
            self._publish_diagnostics(now, fresh)

    def _update_odometry(self) -> list:
        """Read the simulated encoders into the wheel odometry; return the measurements."""
        measurements = self.io.read()
        self.odometry.update([m.steer_angle for m in measurements],
                             [m.drive_position for m in measurements],
                             [m.drive_velocity for m in measurements])
        return measurements

    def _publish_diagnostics(self, now: int, fresh: bool) -> None:
        """Publish whether commands are fresh, the simulated time, the pose and the scrub."""
        self._last_diagnostics_ns = now
        plant = self.io.plant
        level, message = (OK, 'driving') if fresh else (WARN, 'no fresh module_commands: '
                                                              'drive stopped')
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [diagnostic_status(
            self.get_fully_qualified_name(), self.get_name(), level, message, {
                'sim_time': self.ticks * self.dt_ns * 1e-9, 'ticks': self.ticks,
                'x': plant.pose.x, 'y': plant.pose.y, 'yaw': plant.pose.theta,
                'scrub': plant.scrub, 'rejected_commands': self.commands.rejected})]
        self.diagnostics_pub.publish(array)


def main(args=None):
    """Run the swerve_sim_hardware node until SIGINT/SIGTERM."""
    raise SystemExit(run_node(SimHardwareNode, args))


if __name__ == '__main__':
    main()
