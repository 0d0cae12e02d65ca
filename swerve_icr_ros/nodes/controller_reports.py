"""
What the controller shows people and tools: logs, goal status, markers, diagnostics.

:class:`ControllerReports` is the part of the controller node
(:class:`~swerve_icr_ros.nodes.controller_node.ControllerNode`) that only reports: it reads
the node's state (the supervisor, the last output, odometry times) and publishes it; it
never changes what the robot does.
"""

import math

from action_msgs.msg import GoalInfo, GoalStatus as GoalStatusMessage, GoalStatusArray
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.time import Time

from swerve_icr_ros.core.controller import ControllerState
from swerve_icr_ros.motion.requests import GoalStatus
from swerve_icr_ros.nodes.markers import controller_markers
from swerve_icr_ros.nodes.ros_common import diagnostic_status, ERROR, OK, stamp_key, WARN


class ControllerReports:
    """The controller node's reports (a mixin of ControllerNode; it only publishes)."""

    def _log_state_change(self, output) -> None:
        """Log once when the goal is reached or left."""
        if output.state is self._last_state:
            return
        self._last_diagnostics_ns = 0   # a change of state is reported at the next tick
        if output.state is ControllerState.REACHED:
            error = output.error
            self.get_logger().info(
                f'goal reached: position error {math.hypot(error[0], error[1]):.2g} m, '
                f'heading error {error[2]:.2g} rad')
        elif self._last_state is ControllerState.REACHED:
            self.get_logger().info('pushed off the goal: tracking again')
        self._last_state = output.state

    def _publish_status_changes(self) -> None:
        """Publish the newest goal record on ~/goal_status and log aborts with their reason."""
        changes = self.supervisor.changes()
        for record in changes:
            if record.status is GoalStatus.ABORTED and record.reason.startswith('rejected'):
                continue  # logged where it was judged
            if record.status in (GoalStatus.ABORTED, GoalStatus.CANCELED):
                self.get_logger().warn(f'goal {record.status.name}: {record.reason}')
        if changes:
            self._last_diagnostics_ns = 0   # the goal's fate is reported at the next tick
        # One message per change, oldest first: a preempted goal's ABORTED reaches its
        # sender before the new goal's ACCEPTED; a late subscriber gets the newest.
        for record in changes:
            status = GoalStatusMessage(status=int(record.status), goal_info=GoalInfo(
                stamp=Time(nanoseconds=record.stamp_ns).to_msg()))
            status.goal_info.goal_id.uuid = list(record.goal_id)
            self.status_pub.publish(GoalStatusArray(status_list=[status]))

    def _publish_markers(self) -> None:
        """Draw the footprint, the commanded wheels, the ICR and the goal for RViz."""
        if self.markers_pub.get_subscription_count() == 0:
            return   # nobody watches: save the building
        out, goal = self._output, self.controller.goal
        self.markers_pub.publish(controller_markers(
            self.geometry, self.get_clock().now().to_msg(), self.frames.base_frame,
            self.frames.odom_frame, out.steer_angles, out.drive_speeds, out.icr,
            goal.as_array() if goal is not None else None))

    def _publish_diagnostics(self, now: int) -> None:
        """Publish the state, error, k_p, scales, master input u and the goal's fate."""
        self._last_diagnostics_ns = now
        out, goal, record = self._output, self.controller.goal, self.supervisor.record
        if self.supervisor.fault:
            level, state = ERROR, self.controller.state.value
            message = f'{self.supervisor.fault}: stopped, goal aborted'
        elif not self.supervisor.odometry_valid and self._last_odom_ns is not None:
            level, state = WARN, 'odometry lost'
            message = (f'no valid odometry for > {self.timing.odom_timeout:g} s on '
                       f'{self.resolve_topic_name("odom")}: stopped')
        elif self.other_commanders:
            level, state = WARN, self.controller.state.value
            message = f'{state}; other publishers on module_commands: the hardware holds'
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
            'goal_status': record.status.name if record is not None else 'none',
            'goal_reason': record.reason if record is not None else '',
            'odom_stamp': (stamp_key(self._last_odom_stamp)
                           if self._last_odom_stamp is not None else 'none'),
            'odom_age': age,
            'steer_alignment': ('active' if self._alignment_active
                                else 'on, no joint_states'
                                if self.controller.config.steer_alignment else 'off'),
            'rejected_odometry': self.supervisor.rejected_odometry,
            'rejected_cmd_vel': self._rejected_twists,
            'aborted_commands': self.supervisor.aborted_commands,
            'other_commanders': ', '.join(self.other_commanders) or 'none',
            'mode': self.supervisor.motion.mode.value,
        }
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [diagnostic_status(self.get_fully_qualified_name(), self.get_name(),
                                          level, message, values)]
        self.diagnostics_pub.publish(array)
