"""
The ``swerve_controller`` node: odometry in, the master-slave wheel commands out.

A thin adapter over :class:`~swerve_icr_ros.core.controller.MasterSlaveController`. Every
odometry message is answered at once by one ``module_commands`` message carrying the same
header stamp, so a command follows the odometry it answers with the least delay and anyone
can tell which odometry a command answers. Goals (``goal_pose``) and measured steer angles
(``joint_states``) are only stored by their callbacks; the odometry handler applies them.

A watchdog on the steady clock stops the robot (zero drive, steer held) when no valid
odometry came for ``odom_timeout`` and reports WARN on ``/diagnostics``; fresh odometry
resumes the goal.

Topics: ``odom`` (nav_msgs/Odometry), ``goal_pose`` (geometry_msgs/PoseStamped) and
``joint_states`` (sensor_msgs/JointState) in; ``module_commands`` (sensor_msgs/JointState),
``~/icr`` (geometry_msgs/PointStamped, while the robot turns) and ``/diagnostics`` out.
"""

import dataclasses
from dataclasses import dataclass
import math
from typing import Optional

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Odometry
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState

from swerve_icr_ros.core.controller import ControllerConfig, ControllerState, MasterSlaveController
from swerve_icr_ros.core.parameters import check_ranges, parameter, parameter_specs
from swerve_icr_ros.nodes.ros_common import (
    coerce, declare_config, declare_geometry, diagnostic_status, module_commands_message, OK,
    pose_from_message, run_node, stamp_key, WARN)

#: Watchdog period (s) unless odom_timeout is shorter than twice this.
WATCHDOG_PERIOD = 0.05

#: The parameters that may change at run time, by name.
TUNABLE = {spec.name: spec for spec in parameter_specs(ControllerConfig)
           if not spec.read_only}


@dataclass(frozen=True)
class ControllerNodeConfig:
    """The controller node's own timing."""

    odom_timeout: float = parameter(0.5, 'no valid odometry for this long -> zero drive, '
                                    'steer held', unit='s', low=0.01, high=60.0)
    diagnostics_period: float = parameter(0.1, 'seconds between /diagnostics messages; '
                                          '0 = one per control cycle', unit='s', low=0.0,
                                          high=60.0)

    def __post_init__(self):
        """Check the ranges, naming the parameter."""
        check_ranges(self)


class ControllerNode(Node):
    """Drives the robot to the latest accepted goal with the master-slave controller."""

    def __init__(self, **kwargs):
        """
        Declare and validate the parameters, then wire topics and the watchdog.

        Raises ValueError naming the parameter when one is out of range or inconsistent.
        """
        super().__init__('swerve_controller', **kwargs)
        self.geometry = declare_geometry(self)
        config = declare_config(self, ControllerConfig)
        node_config = declare_config(self, ControllerNodeConfig)
        self.odom_timeout = node_config.odom_timeout
        self.diagnostics_period = node_config.diagnostics_period
        self.controller = MasterSlaveController(self.geometry, config)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)

        self._steer_index = {self.geometry.steer_joint(i): i
                             for i in range(self.geometry.module_count)}
        self._odom_frame: Optional[str] = None
        self._last_odom_ns: Optional[int] = None
        self._last_odom_stamp = None
        self._odom_lost = True
        self._rejected_odometry = 0
        self._pending_goal: Optional[PoseStamped] = None
        self._goal_key = None
        self._goal_stamp = ''
        self._goal_result = 'none'
        self._steer_angles: Optional[np.ndarray] = None
        self._steer_ns: Optional[int] = None
        self._alignment_active = False
        self._ever_tracked = False
        self._last_state = self.controller.state
        self._output = self.controller.hold()
        self._last_diagnostics_ns = 0

        self.command_pub = self.create_publisher(JointState, 'module_commands', 10)
        self.icr_pub = self.create_publisher(PointStamped, '~/icr', 10)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Odometry, 'odom', self._on_odometry, 10)
        self.create_subscription(PoseStamped, 'goal_pose', self._on_goal, 10)
        self.create_subscription(JointState, 'joint_states', self._on_joint_states, 10)
        self.watchdog_period = min(WATCHDOG_PERIOD, self.odom_timeout / 2.0)
        self.create_timer(self.watchdog_period, self._on_watchdog, clock=self.steady)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(
            f'master {self.geometry.names[self.geometry.master]}, k_p = {config.kp:g} 1/s'
            f'{" (auto gain)" if config.auto_gain else ""}; waiting for odometry on '
            f'{self.resolve_topic_name("odom")}')

    # ---- callbacks: store -------------------------------------------------------------

    def _on_goal(self, msg: PoseStamped) -> None:
        """Store the goal; the next odometry message checks and applies it."""
        self._pending_goal = msg

    def _on_joint_states(self, msg: JointState) -> None:
        """Store the measured steer angles, if the message has all of them and they are finite."""
        angles = np.full(self.geometry.module_count, math.nan)
        for name, position in zip(msg.name, msg.position):
            i = self._steer_index.get(name)
            if i is not None:
                angles[i] = position
        if np.all(np.isfinite(angles)):
            self._steer_angles = angles
            self._steer_ns = self.steady.now().nanoseconds

    # ---- odometry-driven handler: act --------------------------------------------------

    def _on_odometry(self, msg: Odometry) -> None:
        """Answer one odometry message with one module_commands message (same stamp)."""
        pose = pose_from_message(msg.pose.pose)
        if not pose.is_finite():
            self._rejected_odometry += 1
            self.get_logger().warn(f'rejected odometry with non-finite pose {pose}',
                                   throttle_duration_sec=1.0)
            return
        now = self.steady.now().nanoseconds
        if self._odom_lost and self._last_odom_ns is not None:
            self.get_logger().info('odometry is back: resuming')
        self._odom_lost = False
        self._last_odom_ns = now
        self._last_odom_stamp = msg.header.stamp
        self._odom_frame = msg.header.frame_id
        measured = self._fresh_steer_angles(now)
        if self.controller.goal is None and not self._ever_tracked and measured is not None:
            self.controller.steering.reset(measured)   # hold the wheels where they are
        if self._pending_goal is not None:
            goal, self._pending_goal = self._pending_goal, None
            self._apply_goal(goal, pose)
        self._alignment_active = (self.controller.config.steer_alignment
                                  and measured is not None)
        output = self.controller.update(pose, measured if self._alignment_active else None)
        self.command_pub.publish(module_commands_message(
            self.geometry, msg.header.stamp, output.steer_angles, output.drive_speeds))
        if output.icr is not None:
            icr = PointStamped()
            icr.header = msg.header
            icr.point.x, icr.point.y = float(output.icr[0]), float(output.icr[1])
            self.icr_pub.publish(icr)
        self._output = output
        self._log_state_change(output)
        if self.diagnostics_period == 0.0:
            self._publish_diagnostics(now)

    def _fresh_steer_angles(self, now: int) -> Optional[np.ndarray]:
        """Return the measured steer angles if they are younger than odom_timeout."""
        if self._steer_ns is None or now - self._steer_ns > self.odom_timeout * 1e9:
            return None
        return self._steer_angles

    def _apply_goal(self, msg: PoseStamped, pose) -> None:
        """Check a stored goal against the odometry frame and start driving to it."""
        goal = pose_from_message(msg.pose)
        frame = msg.header.frame_id
        q = msg.pose.orientation
        key = (stamp_key(msg.header.stamp), frame, goal)
        if key == self._goal_key and msg.header.stamp.sec + msg.header.stamp.nanosec > 0:
            return  # the same goal again (send_goal repeats until confirmed)
        self._goal_stamp = key[0]
        reason = None
        if not goal.is_finite() or not math.isfinite(msg.pose.position.z):
            reason = f'goal is not finite ({goal})'
        elif math.hypot(q.x, q.y, q.z, q.w) < 1e-6:
            reason = 'goal orientation is a zero quaternion (no yaw)'
        elif frame not in ('', self._odom_frame):
            reason = (f"goal frame '{frame}' is neither empty nor the odometry frame "
                      f"'{self._odom_frame}'")
        if reason is not None:
            self._goal_result = f'rejected: {reason}'
            self.get_logger().error(f'goal rejected: {reason}; keeping the previous goal')
        else:
            kp = self.controller.set_goal(goal, pose)
            self._goal_key = key
            self._ever_tracked = True
            self._goal_result = 'accepted'
            self.get_logger().info(
                f'goal accepted: x={goal.x:.4g} m, y={goal.y:.4g} m, yaw={goal.theta:.4g} rad '
                f'from ({pose.x:.4g}, {pose.y:.4g}, {pose.theta:.4g}); k_p = {kp:.4g} 1/s, '
                f'tau = {1.0 / kp:.3g} s')
        self._last_diagnostics_ns = 0   # report the outcome at once

    def _log_state_change(self, output) -> None:
        """Log once when the goal is reached or left."""
        if output.state is self._last_state:
            return
        if output.state is ControllerState.REACHED:
            error = output.error
            self.get_logger().info(
                f'goal reached: position error {math.hypot(error[0], error[1]):.2g} m, '
                f'heading error {error[2]:.2g} rad')
        elif self._last_state is ControllerState.REACHED:
            self.get_logger().info('pushed off the goal: tracking again')
        self._last_state = output.state

    # ---- timer: watchdog and diagnostics ----------------------------------------------

    def _on_watchdog(self) -> None:
        """Stop the robot while odometry is missing; publish diagnostics when due."""
        now = self.steady.now().nanoseconds
        stale = (self._last_odom_ns is None
                 or now - self._last_odom_ns > self.odom_timeout * 1e9)
        if stale:
            if not self._odom_lost:
                self.get_logger().warn(
                    f'no odometry for {self.odom_timeout:g} s: zero drive, steer held')
            self._odom_lost = True
            n = self.geometry.module_count
            self.command_pub.publish(module_commands_message(
                self.geometry, self.get_clock().now().to_msg(), [math.nan] * n, [0.0] * n))
        period_ns = (self.diagnostics_period or self.watchdog_period) * 1e9
        if now - self._last_diagnostics_ns >= period_ns or (
                self.diagnostics_period == 0.0 and stale):
            self._publish_diagnostics(now)

    def _publish_diagnostics(self, now: int) -> None:
        """Publish the state, error, k_p, scale, master input u and the last goal's outcome."""
        self._last_diagnostics_ns = now
        out = self._output
        goal = self.controller.goal
        if self._odom_lost:
            level, state = WARN, 'odometry lost'
            message = (f'no odometry for > {self.odom_timeout:g} s on '
                       f'{self.resolve_topic_name("odom")}: stopped')
        else:
            level, state = OK, self.controller.state.value
            message = state
        age = (math.inf if self._last_odom_ns is None
               else (now - self._last_odom_ns) * 1e-9)
        values = {
            'state': state,
            'error_x': float(out.error[0]), 'error_y': float(out.error[1]),
            'error_yaw': float(out.error[2]),
            'kp': float(self.controller.kp), 'scale': float(out.scale),
            'desaturation_scale': float(out.desaturation),
            'steer_alignment_scale': float(out.alignment),
            'u_x': float(out.u[0]), 'u_y': float(out.u[1]), 'omega': float(out.u[2]),
            'goal_x': goal.x if goal is not None else 'none',
            'goal_y': goal.y if goal is not None else 'none',
            'goal_yaw': goal.theta if goal is not None else 'none',
            'last_goal_stamp': self._goal_stamp, 'last_goal_result': self._goal_result,
            'goal_pending': self._pending_goal is not None,
            'odom_stamp': (stamp_key(self._last_odom_stamp)
                           if self._last_odom_stamp is not None else 'none'),
            'odom_age': age,
            'steer_alignment': ('active' if self._alignment_active
                                else 'on, no joint_states'
                                if self.controller.config.steer_alignment
                                else 'off'),
            'rejected_odometry': self._rejected_odometry,
        }
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [diagnostic_status(self.get_fully_qualified_name(), self.get_name(),
                                          level, message, values)]
        self.diagnostics_pub.publish(array)

    # ---- parameters at run time -------------------------------------------------------

    def _config_with(self, parameters) -> ControllerConfig:
        """Return the controller config with ``parameters`` applied (ValueError if unsafe)."""
        changes = {p.name: coerce(TUNABLE[p.name], p.value) for p in parameters
                   if p.name in TUNABLE}
        return dataclasses.replace(self.controller.config, **changes)

    def _validate_parameters(self, parameters) -> SetParametersResult:
        """Refuse a run-time parameter change the controller cannot take."""
        try:
            self._config_with(parameters)
        except (TypeError, ValueError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        """Apply accepted changes: a new k_p takes effect at once unless auto gain is on."""
        config = self._config_with(parameters)
        self.controller.config = config
        if not config.auto_gain and any(p.name == 'kp' for p in parameters):
            self.controller.kp = config.kp
        if any(p.name in TUNABLE for p in parameters):
            self.get_logger().info(
                'parameters changed: ' + ', '.join(f'{p.name}={p.value}' for p in parameters))


def main(args=None):
    """Run the swerve_controller node until SIGINT/SIGTERM."""
    raise SystemExit(run_node(ControllerNode, args))


if __name__ == '__main__':
    main()
