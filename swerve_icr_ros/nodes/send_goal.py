"""
``send_goal X Y YAW [--frame odom] [--wait]``: give the controller a goal, no quaternion typing.

Publishes one geometry_msgs/PoseStamped on ``goal_pose`` once the controller subscribes and
follows the controller's ``~/goal_status`` (action_msgs/GoalStatusArray) for the goal's
header stamp. Exit code 0: accepted (with ``--wait``: reached, SUCCEEDED); 1: rejected,
aborted or canceled, with the controller's reason; 2: no answer within ``--timeout``.
A goal the controller has not acknowledged within a second is sent again with a fresh stamp,
so a slow discovery never turns it into a stale goal. :func:`send_request` serves
``send_path`` too.
"""

import argparse
import math
import sys
import time

from action_msgs.msg import GoalStatus, GoalStatusArray
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Quaternion
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args

from swerve_icr_ros.core.se2 import quaternion_from_yaw
from swerve_icr_ros.nodes.ros_common import stamp_key, stamp_ns

#: Seconds without an acknowledgement before a request is sent again (with a new stamp).
REPEAT_PERIOD = 1.0

#: The controller's ~/goal_status QoS: the last status waits for a late subscriber.
STATUS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: GoalStatus numbers that end a request.
ENDED = {GoalStatus.STATUS_SUCCEEDED: 'SUCCEEDED', GoalStatus.STATUS_CANCELED: 'CANCELED',
         GoalStatus.STATUS_ABORTED: 'ABORTED'}


class GoalRejected(RuntimeError):
    """The controller refused, aborted or canceled the request; the message says why."""


def goal_message(x: float, y: float, yaw: float, frame: str, stamp) -> PoseStamped:
    """Return the PoseStamped of a planar goal (yaw in rad about z)."""
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.header.stamp = stamp
    msg.pose.position.x = float(x)
    msg.pose.position.y = float(y)
    qx, qy, qz, qw = quaternion_from_yaw(float(yaw))
    msg.pose.orientation = Quaternion(x=qx, y=qy, z=qz, w=qw)
    return msg


class _StatusWatch:
    """The controller's goal status and its reasons (from /diagnostics), by goal stamp."""

    def __init__(self, node: Node, controller: str):
        """Subscribe ``<controller>/goal_status`` and /diagnostics in ``node``'s namespace."""
        self.statuses = {}   # stamp ns -> last GoalStatus number
        self.reasons = {}    # stamp key -> the controller's words
        self.name = f'{node.get_namespace().rstrip("/")}/{controller}'
        self._node = node
        self._subscriptions = [
            node.create_subscription(GoalStatusArray, f'{controller}/goal_status',
                                     self._on_status, STATUS_QOS),
            node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                     10)]

    def _on_status(self, msg: GoalStatusArray) -> None:
        for status in msg.status_list:
            self.statuses[stamp_ns(status.goal_info.stamp)] = status.status

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == self.name:
                values = {kv.key: kv.value for kv in status.values}
                result = values.get('last_goal_result', '')
                if result.startswith('rejected'):
                    self.reasons[values.get('last_goal_stamp')] = result
                elif values.get('goal_reason'):
                    self.reasons[values.get('last_goal_stamp')] = values['goal_reason']

    def close(self) -> None:
        for subscription in self._subscriptions:
            self._node.destroy_subscription(subscription)


def send_request(node: Node, executor, msg_type, topic: str, make_message, controller: str,
                 timeout: float, wait: bool) -> str:
    """
    Publish ``make_message(stamp)`` on ``topic`` and follow its status; return its name.

    Returns 'ACCEPTED' once the controller executes it (``wait`` false) or 'SUCCEEDED';
    raises GoalRejected with the reason, or TimeoutError saying what to check.
    """
    publisher = node.create_publisher(msg_type, topic, 10)
    watch = _StatusWatch(node, controller)
    deadline = time.monotonic() + timeout
    stamp, sent_at = None, -math.inf
    try:
        while True:
            now = time.monotonic()
            status = watch.statuses.get(stamp_ns(stamp)) if stamp is not None else None
            if status in ENDED:
                if status == GoalStatus.STATUS_SUCCEEDED:
                    return 'SUCCEEDED'
                # The reason comes on /diagnostics, a moment after the status.
                trail = time.monotonic() + 1.5
                while stamp_key(stamp) not in watch.reasons and time.monotonic() < trail:
                    executor.spin_once(timeout_sec=0.05)
                reason = watch.reasons.get(stamp_key(stamp), ENDED[status].lower())
                raise GoalRejected(f'{ENDED[status]}: {reason.removeprefix("rejected: ")}')
            if status is not None and not wait:
                return 'ACCEPTED'
            if now > deadline:
                raise TimeoutError(_no_answer(node, publisher, watch.name, timeout, stamp))
            if status is None and publisher.get_subscription_count() > 0 and (
                    now - sent_at >= REPEAT_PERIOD):
                stamp = node.get_clock().now().to_msg()   # a fresh stamp: never stale
                publisher.publish(make_message(stamp))
                sent_at = now
            executor.spin_once(timeout_sec=0.05)
    finally:
        watch.close()
        node.destroy_publisher(publisher)


def _no_answer(node: Node, publisher, name: str, timeout: float, stamp) -> str:
    """Return what to check when the controller did not answer."""
    topic = publisher.topic_name
    if publisher.get_subscription_count() == 0:
        return (f'nobody subscribes {topic} after {timeout:g} s: is {name} running with '
                'this ROS_DOMAIN_ID and namespace?')
    if stamp is None:
        return f'{name} did not answer within {timeout:g} s'
    return (f'{name} did not finish within {timeout:g} s (it goes on): raise --timeout, or '
            'check its odometry and /diagnostics')


def send_goal(node: Node, executor, x: float, y: float, yaw: float, frame: str = 'odom',
              controller: str = 'swerve_controller', timeout: float = 10.0,
              wait: bool = False) -> str:
    """Send one goal from ``node``; return 'ACCEPTED' or (``wait``) 'SUCCEEDED'."""
    return send_request(node, executor, PoseStamped, 'goal_pose',
                        lambda stamp: goal_message(x, y, yaw, frame, stamp), controller,
                        timeout, wait)


def parse_arguments(argv):
    """Parse ``X Y YAW [--frame F] [--controller NAME] [--timeout S] [--wait]``."""
    parser = argparse.ArgumentParser(
        prog='send_goal', description='Send a planar goal pose to the swerve controller and '
        'wait until it accepts it (or, with --wait, reaches it).')
    parser.add_argument('x', type=float, help='goal x (m)')
    parser.add_argument('y', type=float, help='goal y (m)')
    parser.add_argument('yaw', type=float, help='goal heading (rad)')
    add_common_arguments(parser, 30.0)
    options = parser.parse_args(argv)
    for name in ('x', 'y', 'yaw'):
        if not math.isfinite(getattr(options, name)):
            parser.error(f'{name} must be a finite number')
    return options


def add_common_arguments(parser, timeout: float) -> None:
    """Add --frame, --controller, --timeout (default ``timeout`` s) and --wait."""
    parser.add_argument('--frame', default='odom',
                        help='frame of the request; the odometry frame or empty (default odom)')
    parser.add_argument('--controller', default='swerve_controller',
                        help='node name of the controller (default swerve_controller)')
    parser.add_argument('--timeout', type=float, default=timeout,
                        help=f'seconds to wait for the answer, or with --wait for the end '
                        f'(default {timeout:g})')
    parser.add_argument('--wait', action='store_true',
                        help='wait until the request ends; exit 0 only when it SUCCEEDED')


def run_client(argv, parse, request, node_name: str, what) -> None:
    """
    Run a command-line client: parse, start ROS, ``request(node, executor, options)``.

    ``what(options)`` names the request in the log; exit 0, 1 (refused) or 2 (no answer).
    """
    options = parse(remove_ros_args(argv)[1:])
    rclpy.init(args=argv)
    node = Node(node_name)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    code = 0
    try:
        result = request(node, executor, options)
        node.get_logger().info(f'{what(options)}: {result.lower()}')
    except GoalRejected as error:
        node.get_logger().error(f'{what(options)} refused or ended: {error}')
        code = 1
    except TimeoutError as error:
        node.get_logger().error(str(error))
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 130
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    raise SystemExit(code)


def main(args=None):
    """Send one goal; exit 0 when accepted (or reached with --wait), 1 refused, 2 no answer."""
    run_client(list(sys.argv if args is None else args), parse_arguments,
               lambda node, executor, o: send_goal(node, executor, o.x, o.y, o.yaw, o.frame,
                                                   o.controller, o.timeout, o.wait),
               'send_goal', lambda o: f"goal ({o.x:g}, {o.y:g}, {o.yaw:g}) in '{o.frame}'")


if __name__ == '__main__':
    main()
