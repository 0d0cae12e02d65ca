"""
The ``swerve_survey`` node and the driver that runs a survey plan through the controller.

:class:`SurveyNode` is the ROS side: parameters, the recording, the controller's goal
status and diagnostics, ``follow_path`` and the two services. :class:`SurveyDriver` drives
a plan segment by segment (the contract in :mod:`survey_run`), stops safely on a failure
and writes the verified report.
"""

from collections import deque
import math
import time

from action_msgs.msg import GoalStatus, GoalStatusArray
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Quaternion
from nav_msgs.msg import Odometry, Path
import numpy as np
from rcl_interfaces.msg import Log, Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from std_srvs.srv import Trigger

from swerve_icr_ros.analysis.survey_report import write_survey_report
from swerve_icr_ros.core.kinematics import GeometryConfig
from swerve_icr_ros.core.parameters import parameter_specs
from swerve_icr_ros.core.se2 import quaternion_from_yaw
from swerve_icr_ros.motion.config import MotionConfig
from swerve_icr_ros.nodes.ros_common import declare, declare_configs, pose_from_message, stamp_ns
from swerve_icr_ros.survey.config import SurveyConfig
from swerve_icr_ros.survey.execution import (cruise_speeds, segment_timeout, SegmentResult,
                                             survey_problems)
from swerve_icr_ros.survey.verifier import verify_survey

#: ~/goal_status as the controller publishes it: the last status waits for a late joiner.
STATUS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)

OUTCOMES = {GoalStatus.STATUS_SUCCEEDED: 'succeeded', GoalStatus.STATUS_CANCELED: 'canceled',
            GoalStatus.STATUS_ABORTED: 'aborted'}
REST_TIME, STALL_TIMEOUT = 0.3, 20.0   # robot s still = at rest; wall s without odometry


class SurveyNode(Node):
    """``swerve_survey``: parameters, recording, goal status, follow_path, services."""

    CONFIGS = (GeometryConfig, SurveyConfig)

    def __init__(self, record_topic: str = 'odom', **kwargs):
        """Declare the parameters (ValueError naming one) and wire the topics."""
        super().__init__('swerve_survey', **kwargs)
        configs = declare_configs(self, self.CONFIGS)
        self.geometry = configs[GeometryConfig].geometry()
        self.survey = configs[SurveyConfig]
        # The controller's limit, read from the same (flat) parameter file: the plan's
        # corner times assume it.
        self.max_wheel_acceleration = declare(self, next(
            s for s in parameter_specs(MotionConfig) if s.name == 'max_wheel_acceleration'))
        self.controller = self.get_namespace().rstrip('/') + '/swerve_controller'
        self.record_topic = self.resolve_topic_name(record_topic)
        self.controller_logger = self.controller.strip('/').replace('/', '.')
        self.track = {}        # stamp ns -> (x, y, yaw) of the recorded topic
        self.recent = deque(maxlen=2000)   # (stamp ns, x, y), newest last
        self.odometry = None   # (stamp ns, Pose2D, frame) of the newest odometry
        self.odometry_wall = None
        self.statuses = {}     # path stamp ns -> newest action_msgs/GoalStatus
        self.diagnostics = {}  # the controller's newest status values
        self.create_subscription(Odometry, 'odom', self._on_odometry, 100)
        self.create_subscription(Odometry, record_topic, self._on_record, 1000)
        self.create_subscription(GoalStatusArray, 'swerve_controller/goal_status',
                                 self._on_status, STATUS_QOS)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 100)
        self.controller_logs = []   # the controller's warnings and errors from /rosout
        self.create_subscription(Log, '/rosout', self._on_log, 100)
        self.path_pub = self.create_publisher(Path, 'follow_path', 10)
        self.set_parameters_client = self.create_client(
            SetParameters, 'swerve_controller/set_parameters')
        self.cancel_client = self.create_client(Trigger, 'swerve_controller/cancel')

    def _on_odometry(self, msg: Odometry) -> None:
        self.odometry = (stamp_ns(msg.header.stamp), pose_from_message(msg.pose.pose),
                         msg.header.frame_id)
        self.odometry_wall = time.monotonic()

    def _on_record(self, msg: Odometry) -> None:
        pose = pose_from_message(msg.pose.pose)
        self.track[stamp_ns(msg.header.stamp)] = (pose.x, pose.y, pose.theta)
        self.recent.append((stamp_ns(msg.header.stamp), pose.x, pose.y))

    def _on_status(self, array: GoalStatusArray) -> None:
        for status in array.status_list:
            self.statuses[stamp_ns(status.goal_info.stamp)] = status

    def _on_diagnostics(self, array: DiagnosticArray) -> None:
        for status in array.status:
            if status.name == self.controller:
                self.diagnostics = {kv.key: kv.value for kv in status.values}

    def _on_log(self, msg: Log) -> None:
        if msg.name == self.controller_logger and msg.level >= Log.WARN:
            self.controller_logs.append(msg.msg)

    def controller_has_odometry(self) -> bool:
        """Return whether the controller's diagnostics show odometry younger than 0.5 s."""
        try:
            return float(self.diagnostics.get('odom_age', 'inf')) < 0.5
        except ValueError:
            return False

    def path_message(self, poses, frame: str, stamp) -> Path:
        """Return a nav_msgs/Path through ``poses`` (Pose2D) in ``frame``, stamped."""
        msg = Path()
        msg.header.stamp, msg.header.frame_id = stamp, frame
        for pose in poses:
            item = PoseStamped()
            item.header = msg.header
            item.pose.position.x, item.pose.position.y = float(pose.x), float(pose.y)
            qx, qy, qz, qw = quaternion_from_yaw(float(pose.theta))
            item.pose.orientation = Quaternion(x=qx, y=qy, z=qz, w=qw)
            msg.poses.append(item)
        return msg


class SurveyDriver:
    """Drives a plan through the controller and writes the verified report."""

    def __init__(self, node: SurveyNode, executor, session=None):
        """Use ``node`` spun by ``executor``; ``session`` (a SimSession) is watched."""
        self.node, self.executor, self.session = node, executor, session
        self.log = node.get_logger()
        self._last_stamp_ns = 0
        self.t0_ns = None

    def robot_ns(self) -> int:
        """Return the stamp of the newest odometry (the robot's clock), or -1."""
        return self.node.odometry[0] if self.node.odometry else -1

    def spin_until(self, condition, what: str, wall_timeout: float = 30.0,
                   deadline_ns: int = None) -> bool:
        """
        Spin until ``condition()``: True; False once the robot's clock passes ``deadline_ns``.

        RuntimeError when a simulation child dies, odometry stalls for STALL_TIMEOUT wall
        seconds (with a robot deadline) or ``wall_timeout`` passes (without one).
        """
        start = time.monotonic()
        while not condition():
            if self.session is not None:
                self.session.check()
            now = time.monotonic()
            if deadline_ns is None and now - start > wall_timeout:
                raise RuntimeError(f'timed out after {wall_timeout:g} s waiting for {what}')
            if deadline_ns is not None:
                if self.robot_ns() >= deadline_ns:
                    return False
                if now - max(start, self.node.odometry_wall or start) > STALL_TIMEOUT:
                    raise RuntimeError(f'no odometry for {STALL_TIMEOUT:g} s while waiting '
                                       f'for {what}')
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def wait_for_odometry(self):
        """Return the robot's pose from the first odometry, and wait for the controller."""
        node = self.node
        self.spin_until(lambda: node.odometry is not None and node.track,
                        f'odometry on {node.resolve_topic_name("odom")}')
        self.spin_until(lambda: node.count_subscribers(node.resolve_topic_name('follow_path'))
                        and node.set_parameters_client.service_is_ready()
                        and node.cancel_client.service_is_ready()
                        and node.controller_has_odometry(),
                        f'the controller {node.controller} with odometry (follow_path, '
                        f'set_parameters, cancel, /diagnostics)')
        return node.odometry[1]

    def call(self, client, request, what: str):
        """Call a service and return its response (RuntimeError after 10 s)."""
        future = client.call_async(request)
        self.spin_until(future.done, what, wall_timeout=10.0)
        return future.result()

    def set_path_speed(self, speed: float) -> str:
        """Set the controller's path_speed; return '' or why it was refused."""
        value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(speed))
        request = SetParameters.Request(parameters=[Parameter(name='path_speed', value=value)])
        result = self.call(self.node.set_parameters_client, request, 'set path_speed')
        first = result.results[0] if result.results else None
        return '' if first is not None and first.successful else (
            f'path_speed {speed} refused: {first.reason if first else "no answer"}')

    def fresh_stamp(self):
        """Return a non-zero node-clock stamp later than every earlier one."""
        now = max(self.node.get_clock().now().nanoseconds, self._last_stamp_ns + 1)
        self._last_stamp_ns = now
        return Time(nanoseconds=now).to_msg(), now

    def drive_segment(self, index: int, segment, estimate: float) -> SegmentResult:
        """Drive one segment as one path; return how it ended."""
        node = self.node
        result = SegmentResult(index, segment.label, segment.kind, segment.speed)
        refused = self.set_path_speed(segment.speed)
        start_ns = self.robot_ns()
        result.t_start = (start_ns - self.t0_ns) * 1e-9
        if refused:
            result.outcome, result.reason = 'aborted', refused
            return result
        stamp, key = self.fresh_stamp()
        logs_before = len(node.controller_logs)
        node.path_pub.publish(node.path_message(segment.poses, node.odometry[2], stamp))
        timeout = segment_timeout(estimate)

        def ended():
            status = node.statuses.get(key)
            return status is not None and status.status in OUTCOMES
        if self.spin_until(ended, f'the end of {segment.label}',
                           deadline_ns=start_ns + int(timeout * 1e9)):
            result.outcome = OUTCOMES[node.statuses[key].status]
            result.t_end = (self.robot_ns() - self.t0_ns) * 1e-9
            if not result.succeeded:
                result.reason = self.reason(node.statuses[key].status, logs_before)
        else:
            result.outcome = 'timed out'
            result.reason = f'no end within {timeout:.1f} s'
            result.t_end = (self.robot_ns() - self.t0_ns) * 1e-9
        return result

    def reason(self, status: int, logs_before: int) -> str:
        """
        Return the controller's reason for an ended path: /diagnostics, else its log.

        /diagnostics (``goal_status``, ``goal_reason``) within 1 s; a path refused outright
        may not reach them, so then the controller's newest warning or error on /rosout
        since the path was sent.
        """
        name = {GoalStatus.STATUS_CANCELED: 'CANCELED', GoalStatus.STATUS_ABORTED: 'ABORTED'}
        try:
            self.spin_until(lambda: self.node.diagnostics.get('goal_status') == name[status],
                            'the reason on /diagnostics', wall_timeout=1.0)
            return self.node.diagnostics.get('goal_reason', '') or 'no reason given'
        except RuntimeError:
            logs = self.node.controller_logs[logs_before:]
            return f'the controller: {logs[-1]}' if logs else 'no reason given'

    def drive(self, plan) -> list:
        """Drive every segment in order; on a failure cancel, come to rest, skip the rest."""
        self.t0_ns = self.robot_ns()
        results = [SegmentResult(i, s.label, s.kind, s.speed)
                   for i, s in enumerate(plan.segments)]
        for i, segment in enumerate(plan.segments):
            estimate = segment.duration(plan.acceleration, self.node.survey.arrival_time)
            self.log.info(f'segment {i + 1}/{len(results)}: {segment.label} at '
                          f'{segment.speed:g} m/s, about {estimate:.1f} s')
            if segment.kind == 'survey':
                self.wait_at_rest()   # the lane starts from rest at its first pose
            results[i] = self.drive_segment(i, segment, estimate)
            if not results[i].succeeded:
                self.log.error(results[i].describe())
                self.stop_safely()
                break
        else:
            self.wait_at_rest()   # the recording ends with the robot stopped
        return results

    def stop_safely(self) -> None:
        """Cancel the path and wait until the robot is at rest."""
        try:
            self.call(self.node.cancel_client, Trigger.Request(), 'cancel')
        except RuntimeError as error:
            self.log.error(f'cancel: {error}')
        self.wait_at_rest()

    def wait_at_rest(self) -> None:
        """Spin until the recorded pose moved less than 0.1 mm over the last REST_TIME."""
        def at_rest():
            recent = np.array(self.node.recent)
            if len(recent) < 2 or recent[-1, 0] - recent[0, 0] < REST_TIME * 1e9:
                return False
            still = recent[recent[:, 0] >= recent[-1, 0] - REST_TIME * 1e9, 1:]
            return np.ptp(still, axis=0).max() < 1e-4
        self.spin_until(at_rest, 'the robot at rest', wall_timeout=30.0)

    def recording(self):
        """Return (times s from the first segment, poses (N, 3)) of the recorded run."""
        stamps = sorted(s for s in self.node.track if s >= self.t0_ns)
        times = np.array([(s - self.t0_ns) * 1e-9 for s in stamps])
        return times, np.array([self.node.track[s] for s in stamps])

    def finish(self, plan, results, output, exits) -> int:
        """Verify the recording, write the report, print the table; return the exit code."""
        config, geometry = self.node.survey, self.node.geometry
        times, poses = self.recording()
        np.savetxt(output / 'recording.csv', np.column_stack([times, poses]), delimiter=',',
                   header=f'{self.node.record_topic}: t (s), x (m), y (m), yaw (rad)')
        for result in results:
            if result.kind == 'survey' and result.succeeded:
                result.cruise = cruise_speeds(times, poses, config.footprint, config.polygon,
                                              result.t_start, result.t_end,
                                              config.speed_window)
        report = verify_survey(times, poses, config.footprint, geometry.positions,
                               config.wheel_contact_width, config.area, config.survey_speed,
                               geometry.names, config.cell_size, config.speed_tolerance,
                               config.speed_window)
        problems = survey_problems(results, report.coverage, len(report.violations),
                                   config.survey_speed) + list(exits)
        summary = write_survey_report(output, times, poses, report, config.footprint,
                                      geometry.positions, geometry.names, plan.sensor_width,
                                      plan, config.speed_window, notes=problems,
                                      segment_results=[r.to_dict() for r in results])
        print(summary_table(summary, results))
        verdict = 'complete and verified' if not problems else 'NOT complete: ' + '; '.join(
            problems)
        print(f'survey {verdict}; wrote {output}/coverage.png, speed.png, report.md, '
              'report.json')
        return 0 if not problems else 1


def summary_table(summary: dict, results) -> str:
    """Return the short table printed at the end: the run's numbers and each segment."""
    lines = ['| coverage | violations | time (s) | planned (s) | efficiency |',
             '|---|---|---|---|---|',
             f'| {100 * summary["coverage"]:.3f} % | {summary["violation_count"]} | '
             f'{summary["total_time"]:.1f} | {summary.get("estimated_time", math.nan):.1f} | '
             f'{summary["efficiency"]:.3f} |', '',
             '| segment | kind | outcome | speed (m/s) | over the area: mean [min, max] '
             '(m/s) |',
             '|---|---|---|---|---|']
    for r in results:
        cruise = (f'{r.cruise["mean"]:.5f} [{r.cruise["min"]:.5f}, {r.cruise["max"]:.5f}]'
                  if r.cruise else '')
        lines.append(f'| {r.index + 1} {r.label} | {r.kind} | {r.outcome} | {r.speed:g} | '
                     f'{cruise} |')
    return '\n'.join(lines)
