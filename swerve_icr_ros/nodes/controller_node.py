"""
The ``swerve_controller`` node: odometry in, the master-slave wheel commands out.

A thin adapter over :class:`~swerve_icr_ros.motion.supervisor.Supervisor`, which checks
every request and odometry message, keeps each goal's status, and turns odometry into wheel
commands through the motion commander (planned reference, acceleration limit) and the
:class:`~swerve_icr_ros.core.controller.MasterSlaveController` (eq. 21, 5-8, 11-12). Every
odometry message is answered at once by one ``module_commands`` message with the same
header stamp. Goals, paths and velocity commands are checked by their callbacks and start
on the next odometry; measured steer angles (``joint_states``) are stored.

Safety: no valid odometry for ``odom_timeout`` aborts the goal and stops the robot (zero
drive, steer held) until a new request; ``~/cancel`` decelerates to rest; on SIGINT/SIGTERM
the node publishes zero drive before it exits; while another node also publishes
``module_commands`` it names it (the hardware nodes hold zero drive then).

Topics: ``odom``, ``goal_pose``, ``follow_path``, ``cmd_vel``, ``joint_states`` in;
``module_commands``, ``~/goal_status`` (action_msgs/GoalStatusArray, transient local),
``~/control`` (u) and ``~/icr`` (while subscribed), ``~/markers`` (RViz),
``robot_description`` (the URDF from the geometry, transient local) and ``/diagnostics``
out. Service: ``~/cancel`` (std_srvs/Trigger). The reports live in
:mod:`~swerve_icr_ros.nodes.controller_reports`.
"""

import dataclasses
from dataclasses import dataclass
import math
from typing import Optional

from action_msgs.msg import GoalStatusArray
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from swerve_icr_ros.core.controller import ControllerConfig, MasterSlaveController
from swerve_icr_ros.core.frames import FramesConfig
from swerve_icr_ros.core.kinematics import GeometryConfig
from swerve_icr_ros.core.parameters import check_ranges, parameter, parameter_specs
from swerve_icr_ros.core.urdf import robot_description
from swerve_icr_ros.motion.config import MotionConfig
from swerve_icr_ros.motion.supervisor import GoalStatus, Supervisor, SupervisorConfig
from swerve_icr_ros.nodes.controller_reports import ControllerReports
from swerve_icr_ros.nodes.ros_common import (
    coerce, declare_configs, module_commands_message, pose_from_message, publisher, run_node,
    stamp_key, stamp_ns)
# visualization_msgs sorts after swerve_icr_ros: the lint's import order is alphabetical.
from visualization_msgs.msg import MarkerArray

#: Watchdog period (s) unless odom_timeout is shorter than twice this.
WATCHDOG_PERIOD = 0.1

#: Seconds between ~/markers messages: enough for a person watching RViz.
MARKERS_PERIOD = 0.2

#: Seconds between checks for another publisher on module_commands.
COMMANDERS_PERIOD = 1.0

#: The parameters that may change at run time, by name, with the config they belong to.
TUNABLE = {spec.name: (config, spec) for config in (ControllerConfig, MotionConfig)
           for spec in parameter_specs(config) if not spec.read_only}

#: ~/goal_status: the last status stays for a subscriber that joins late.
STATUS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


@dataclass(frozen=True)
class ControllerNodeConfig:
    """The controller node's own timing."""

    odom_timeout: float = parameter(0.5, 'no valid odometry for this long -> zero drive, '
                                    'steer held, goal aborted', unit='s', low=0.01,
                                    high=60.0)
    diagnostics_period: float = parameter(1.0, 'seconds between /diagnostics messages; '
                                          '0 = one per control cycle', unit='s', low=0.0,
                                          high=60.0)
    cmd_vel_stamped: bool = parameter(False, 'cmd_vel is geometry_msgs/TwistStamped '
                                      '(else Twist)')

    def __post_init__(self):
        """Check the ranges, naming the parameter."""
        check_ranges(self)


class ControllerNode(ControllerReports, Node):
    """Drives the robot to the latest accepted goal with the master-slave controller."""

    #: The config classes whose fields are this node's parameters, in declaration order.
    CONFIGS = (GeometryConfig, FramesConfig, ControllerNodeConfig, ControllerConfig,
               MotionConfig, SupervisorConfig)

    def __init__(self, **kwargs):
        """Declare and validate the parameters (ValueError naming one), then wire topics."""
        super().__init__('swerve_controller', **kwargs)
        configs = declare_configs(self, self.CONFIGS)
        self.geometry = configs[GeometryConfig].geometry()
        self.frames = configs[FramesConfig]
        self.timing = configs[ControllerNodeConfig]
        controller = MasterSlaveController(self.geometry, configs[ControllerConfig])
        self.supervisor = Supervisor(controller, configs[SupervisorConfig],
                                     configs[MotionConfig], self.frames.odom_frame)
        self.controller = controller
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._steer_index = {self.geometry.steer_joint(i): i
                             for i in range(self.geometry.module_count)}
        self._last_odom_ns: Optional[int] = None
        self._last_odom_stamp = None
        self._steer_angles: Optional[np.ndarray] = None
        self._steer_ns: Optional[int] = None
        self._alignment_active = False
        self._goal_key = None
        self._goal_stamp, self._goal_result = '', 'none'
        self._last_state = controller.state
        self._output = controller.hold()
        self._last_diagnostics_ns = 0
        self._ticks = 0
        self._rejected_twists = 0
        self.other_commanders = []
        self._wire()
        self.get_logger().info(
            f'master {self.geometry.names[self.geometry.master]}, k_p = '
            f'{controller.config.kp:g} 1/s; waiting for odometry on '
            f'{self.resolve_topic_name("odom")}')

    def _wire(self) -> None:
        """Create the publishers, subscriptions, service, timers and parameter callbacks."""
        self.command_pub = publisher(self, JointState, 'module_commands')
        self.icr_pub = publisher(self, PointStamped, '~/icr')
        self.status_pub = publisher(self, GoalStatusArray, '~/goal_status', STATUS_QOS)
        self.diagnostics_pub = publisher(self, DiagnosticArray, '/diagnostics')
        self.markers_pub = publisher(self, MarkerArray, '~/markers')
        publisher(self, String, 'robot_description', STATUS_QOS).publish(
            String(data=robot_description(self.geometry, self.frames.base_frame)))
        self.create_subscription(Odometry, 'odom', self._on_odometry, 10)
        # The publishers of goals, paths and twists (RViz, Nav2, send_goal, teleop) and of
        # joint_states log QoS mismatches; odom keeps its handlers (our hardware's
        # publisher has none).
        quiet = SubscriptionEventCallbacks(use_default_callbacks=False)
        self.create_subscription(PoseStamped, 'goal_pose', self._on_goal, 10,
                                 event_callbacks=quiet)
        self.create_subscription(JointState, 'joint_states', self._on_joint_states, 10,
                                 event_callbacks=quiet)
        self.create_subscription(Path, 'follow_path', self._on_path, 10,
                                 event_callbacks=quiet)
        self.create_subscription(TwistStamped if self.timing.cmd_vel_stamped else Twist,
                                 'cmd_vel', self._on_cmd_vel, 10, event_callbacks=quiet)
        self.control_pub = publisher(self, TwistStamped, '~/control')
        self.create_service(Trigger, '~/cancel', self._on_cancel)
        self.watchdog_period = min(WATCHDOG_PERIOD, self.timing.odom_timeout / 2.0)
        # One timer for the watchdog, diagnostics, markers and the commander check.
        self.create_timer(self.watchdog_period, self._on_watchdog, clock=self.steady)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

    # ---- callbacks: check and store ---------------------------------------------------

    def _on_goal(self, msg: PoseStamped) -> None:
        """Check the goal now; an accepted one starts on the next odometry message."""
        goal = pose_from_message(msg.pose)
        key = (stamp_key(msg.header.stamp), msg.header.frame_id, goal)
        if key == self._goal_key and (stamp_ns(msg.header.stamp) > 0
                                      or self.supervisor.executing(goal)):
            # The same goal again: a repeat of one stamp, or an unstamped goal published
            # over and over (ros2 topic pub -r): restarting it would restart its reference.
            return
        self._goal_key = key
        q = msg.pose.orientation
        if not math.isfinite(msg.pose.position.z):
            goal = dataclasses.replace(goal, x=math.nan)
        record = self.supervisor.submit_goal(
            goal, msg.header.frame_id, stamp_ns(msg.header.stamp),
            self.get_clock().now().nanoseconds, math.hypot(q.x, q.y, q.z, q.w))
        self._judged(record, key[0], 'goal', f'x={goal.x:.4g} m, y={goal.y:.4g} m, '
                     f'yaw={goal.theta:.4g} rad')

    def _on_path(self, msg: Path) -> None:
        """Check a path now; an accepted one starts from the robot's pose on the next odometry."""
        poses = [pose_from_message(p.pose) for p in msg.poses]
        frames = [msg.header.frame_id] + [p.header.frame_id for p in msg.poses]
        record = self.supervisor.submit_path(poses, frames, stamp_ns(msg.header.stamp),
                                             self.get_clock().now().nanoseconds)
        end = f' to ({poses[-1].x:.4g}, {poses[-1].y:.4g}, {poses[-1].theta:.4g})' if poses else ''
        self._judged(record, stamp_key(msg.header.stamp), 'path', f'{len(poses)} poses{end}')

    def _judged(self, record, key: str, kind: str, detail: str) -> None:
        """Log and report the verdict on a goal or path (diagnostics: last_goal_*, at once)."""
        self._goal_stamp = key
        if record.status is GoalStatus.ABORTED:
            self._goal_result = record.reason
            self.get_logger().error(f'{kind} {record.reason} ({detail}); the robot keeps what '
                                    'it was doing')
        else:
            self._goal_result = 'accepted'
            self.get_logger().info(f'{kind} accepted: {detail}')
        self._publish_status_changes()
        self._last_diagnostics_ns = 0   # report the outcome at once

    def _on_cmd_vel(self, msg) -> None:
        """Drive at the body twist (preempts a goal or path); refuse a non-finite one."""
        twist = msg.twist if self.timing.cmd_vel_stamped else msg
        problem = self.supervisor.submit_twist(twist.linear.x, twist.linear.y,
                                               twist.angular.z)
        if problem:
            self._rejected_twists += 1
            self.get_logger().error(f'rejected cmd_vel: {problem}', throttle_duration_sec=1.0)
        self._publish_status_changes()

    def _on_cancel(self, request, response):
        """Drop the goal and stop; CANCELED."""
        response.success = self.supervisor.cancel()
        response.message = 'canceled' if response.success else 'nothing to cancel'
        self.get_logger().info(f'cancel: {response.message}')
        self._publish_status_changes()
        return response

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
        problem = self.supervisor.odometry_problem(pose, msg.header.frame_id)
        if problem:
            self.supervisor.rejected_odometry += 1
            self.get_logger().warn(f'rejected odometry: {problem}', throttle_duration_sec=1.0)
            return
        now = self.steady.now().nanoseconds
        if not self.supervisor.odometry_valid and self._last_odom_ns is not None:
            self.get_logger().info('odometry is back: stopped until a new goal')
            self._last_diagnostics_ns = 0   # report the change at the next tick
        self._last_odom_ns, self._last_odom_stamp = now, msg.header.stamp
        measured = self._fresh_steer_angles(now)
        if self.controller.goal is None and measured is not None:
            self.controller.steering.reset(measured)   # hold the wheels where they are
        alignment_active = self.controller.config.steer_alignment and measured is not None
        if alignment_active != self._alignment_active:
            self._alignment_active = alignment_active
            self._last_diagnostics_ns = 0
        output = self.supervisor.update(pose, stamp_ns(msg.header.stamp),
                                        measured if self._alignment_active else None)
        self.command_pub.publish(module_commands_message(
            self.geometry, msg.header.stamp, output.steer_angles, output.drive_speeds))
        # The views for people and tools are built only while someone listens: at 100 Hz
        # each message costs about as much as the control law (make bench, CPU).
        if self.control_pub.get_subscription_count() > 0:
            control = TwistStamped()
            control.header = msg.header
            control.twist.linear.x = float(output.u[0])
            control.twist.linear.y = float(output.u[1])
            control.twist.angular.z = float(output.u[2])
            self.control_pub.publish(control)
        if output.icr is not None and self.icr_pub.get_subscription_count() > 0:
            icr = PointStamped()
            icr.header = msg.header
            icr.point.x, icr.point.y = float(output.icr[0]), float(output.icr[1])
            self.icr_pub.publish(icr)
        self._output = output
        self._log_state_change(output)
        self._publish_status_changes()
        if self.timing.diagnostics_period == 0.0:
            self._publish_diagnostics(now)

    def _fresh_steer_angles(self, now: int) -> Optional[np.ndarray]:
        """Return the measured steer angles if they are younger than odom_timeout."""
        if self._steer_ns is None or now - self._steer_ns > self.timing.odom_timeout * 1e9:
            return None
        return self._steer_angles

    # ---- timers: watchdog, other commanders, diagnostics --------------------------------

    def _on_watchdog(self) -> None:
        """Stop the robot while odometry is missing; diagnostics, markers, commanders."""
        now = self.steady.now().nanoseconds
        self._ticks += 1
        if self._ticks % max(1, round(MARKERS_PERIOD / self.watchdog_period)) == 0:
            self._publish_markers()
        if self._ticks % max(1, round(COMMANDERS_PERIOD / self.watchdog_period)) == 0:
            self._check_commanders()
        stale = (self._last_odom_ns is None
                 or now - self._last_odom_ns > self.timing.odom_timeout * 1e9)
        if stale:
            if self.supervisor.odometry_valid:
                self.get_logger().warn(f'no odometry for {self.timing.odom_timeout:g} s: '
                                       'zero drive, steer held, goal aborted')
                self._last_diagnostics_ns = 0
            self.supervisor.odometry_lost()
            self._publish_status_changes()
            self.publish_stop()
        period_ns = (self.timing.diagnostics_period or self.watchdog_period) * 1e9
        if now - self._last_diagnostics_ns >= period_ns or (
                self.timing.diagnostics_period == 0.0 and stale):
            self._publish_diagnostics(now)

    def publish_stop(self) -> None:
        """Publish zero drive with every steer held (the immediate safety stop)."""
        n = self.geometry.module_count
        self.command_pub.publish(module_commands_message(
            self.geometry, self.get_clock().now().to_msg(), [math.nan] * n, [0.0] * n))

    def _check_commanders(self) -> None:
        """Warn (log and diagnostics) while another node publishes module_commands too."""
        me = self.get_fully_qualified_name()
        names = [f'{p.node_namespace.rstrip("/")}/{p.node_name}' for p in
                 self.get_publishers_info_by_topic(self.resolve_topic_name('module_commands'))]
        others = sorted(n for n in names if n != me)
        if others != self.other_commanders:
            self._last_diagnostics_ns = 0
        self.other_commanders = others
        if self.other_commanders:
            self.get_logger().warn(f'other publishers on module_commands: '
                                   f'{", ".join(self.other_commanders)}; the hardware holds '
                                   'zero drive until one is left')

    # ---- parameters at run time, and the end -------------------------------------------

    def _configs_with(self, parameters) -> tuple:
        """Return (controller, motion) configs with ``parameters`` applied (ValueError)."""
        current = {ControllerConfig: self.controller.config,
                   MotionConfig: self.supervisor.motion.config}
        changes = {config: {} for config in current}
        for p in parameters:
            if p.name in TUNABLE:
                config, spec = TUNABLE[p.name]
                changes[config][p.name] = coerce(spec, p.value)
        return tuple(dataclasses.replace(current[c], **changes[c]) for c in current)

    def _validate_parameters(self, parameters) -> SetParametersResult:
        """Refuse a run-time parameter change the controller cannot take."""
        try:
            self._configs_with(parameters)
        except (TypeError, ValueError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        """Apply accepted changes: a new k_p takes effect at once unless auto gain is on."""
        config, motion = self._configs_with(parameters)
        self.supervisor.reconfigure(config, motion)
        if not config.auto_gain and any(p.name == 'kp' for p in parameters):
            self.controller.kp = config.kp
        if any(p.name in TUNABLE for p in parameters):
            self.get_logger().info(
                'parameters changed: ' + ', '.join(f'{p.name}={p.value}' for p in parameters))

    def on_shutdown(self) -> None:
        """Stop the robot before the node goes: zero drive at once, the goal aborted."""
        self.supervisor.halt('the controller is shutting down')
        self._publish_status_changes()
        for _ in range(3):   # the hardware must not wait for its command timeout
            self.publish_stop()


def main(args=None):
    """Run the swerve_controller node until SIGINT/SIGTERM."""
    raise SystemExit(run_node(ControllerNode, args))


if __name__ == '__main__':
    main()
