"""
``send_goal X Y YAW [--frame odom]``: give the controller a goal without typing a quaternion.

Publishes one geometry_msgs/PoseStamped on ``goal_pose`` (yaw turned into a quaternion) once
the controller subscribes, and returns when the controller's ``/diagnostics`` report the goal
(by its header stamp) as accepted: exit code 0; rejected: 1 with the controller's reason;
no answer within ``--timeout``: 2. Until the answer comes the goal is repeated every half
second with the same stamp, which the controller recognizes as the same goal.
"""

import argparse
import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Quaternion
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from swerve_icr_ros.core.se2 import quaternion_from_yaw
from swerve_icr_ros.nodes.ros_common import stamp_key

#: Seconds between repeats of an unconfirmed goal.
REPEAT_PERIOD = 0.5


class GoalRejected(RuntimeError):
    """The controller refused the goal; the message is its reason."""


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


def send_goal(node: Node, executor, x: float, y: float, yaw: float, frame: str = 'odom',
              controller: str = 'swerve_controller', timeout: float = 10.0) -> None:
    """
    Send one goal from ``node`` and spin ``executor`` until the controller confirms it.

    ``controller`` is the controller's node name, in ``node``'s namespace. Raises
    GoalRejected with the controller's reason, or TimeoutError with what to check.
    """
    publisher = node.create_publisher(PoseStamped, 'goal_pose', 10)
    namespace = node.get_namespace().rstrip('/')
    status_name = f'{namespace}/{controller}'
    msg = goal_message(x, y, yaw, frame, node.get_clock().now().to_msg())
    key = stamp_key(msg.header.stamp)
    answer = []

    def on_diagnostics(array: DiagnosticArray) -> None:
        """Keep the controller's verdict on our goal, if this array carries it."""
        for status in array.status:
            if status.name == status_name:
                values = {kv.key: kv.value for kv in status.values}
                if values.get('last_goal_stamp') == key:
                    answer.append(values.get('last_goal_result', ''))

    subscription = node.create_subscription(DiagnosticArray, '/diagnostics',
                                            on_diagnostics, 10)
    deadline = time.monotonic() + timeout
    next_send = None
    try:
        while not answer:
            now = time.monotonic()
            if now > deadline:
                topic = node.resolve_topic_name('goal_pose')
                if publisher.get_subscription_count() == 0:
                    raise TimeoutError(
                        f'nobody subscribes {topic} after {timeout:g} s: is {status_name} '
                        'running with this ROS_DOMAIN_ID and namespace?')
                raise TimeoutError(
                    f'{status_name} did not confirm the goal within {timeout:g} s: does it '
                    'receive odometry? (it applies goals on the next odometry message)')
            if publisher.get_subscription_count() > 0 and (next_send is None
                                                           or now >= next_send):
                publisher.publish(msg)
                next_send = now + REPEAT_PERIOD
            executor.spin_once(timeout_sec=0.05)
    finally:
        node.destroy_subscription(subscription)
        node.destroy_publisher(publisher)
    if answer[0] != 'accepted':
        raise GoalRejected(answer[0].removeprefix('rejected: '))


def parse_arguments(argv):
    """Parse ``X Y YAW [--frame F] [--controller NAME] [--timeout S]`` (ROS args removed)."""
    parser = argparse.ArgumentParser(
        prog='send_goal', description='Send a planar goal pose to the swerve controller and '
        'wait until it accepts it.')
    parser.add_argument('x', type=float, help='goal x (m)')
    parser.add_argument('y', type=float, help='goal y (m)')
    parser.add_argument('yaw', type=float, help='goal heading (rad)')
    parser.add_argument('--frame', default='odom',
                        help='frame of the goal; the odometry frame or empty (default odom)')
    parser.add_argument('--controller', default='swerve_controller',
                        help='node name of the controller (default swerve_controller)')
    parser.add_argument('--timeout', type=float, default=10.0,
                        help='seconds to wait for the controller (default 10)')
    options = parser.parse_args(argv)
    for name in ('x', 'y', 'yaw'):
        if not math.isfinite(getattr(options, name)):
            parser.error(f'{name} must be a finite number')
    return options


def main(args=None):
    """Send one goal; exit 0 when accepted, 1 when rejected, 2 without an answer."""
    argv = list(sys.argv if args is None else args)
    options = parse_arguments(remove_ros_args(argv)[1:])
    rclpy.init(args=argv)
    node = Node('send_goal')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    code = 0
    try:
        send_goal(node, executor, options.x, options.y, options.yaw, options.frame,
                  options.controller, options.timeout)
        node.get_logger().info(
            f'goal ({options.x:g}, {options.y:g}, {options.yaw:g}) in '
            f"'{options.frame}' accepted by {options.controller}")
    except GoalRejected as error:
        node.get_logger().error(f'goal rejected: {error}')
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


if __name__ == '__main__':
    main()
