"""
``send_path X Y YAW [X Y YAW ...] [--frame odom] [--wait]``: a path for the controller.

Publishes one nav_msgs/Path on ``follow_path`` through the given (x, y, yaw) poses, in
order; the controller follows the polyline from where the robot is at its ``path_speed``
(2 in/s by default), stopping at corners, and ends at the last pose. The answer is read
from ``~/goal_status`` as ``send_goal`` does: exit 0 accepted (``--wait``: reached), 1
refused, aborted or canceled (the reason is printed), 2 no answer.
"""

import argparse
import math
import sys

from nav_msgs.msg import Path

from swerve_icr_ros.nodes.send_goal import (add_common_arguments, goal_message, run_client,
                                            send_request)


def path_message(poses, frame: str, stamp) -> Path:
    """Return the Path through ``poses`` ((x, y, yaw) triples), every header ``frame``."""
    msg = Path()
    msg.header.frame_id = frame
    msg.header.stamp = stamp
    msg.poses = [goal_message(x, y, yaw, frame, stamp) for x, y, yaw in poses]
    return msg


def send_path(node, executor, poses, frame: str = 'odom',
              controller: str = 'swerve_controller', timeout: float = 60.0,
              wait: bool = False) -> str:
    """Send one path from ``node``; return 'ACCEPTED' or (``wait``) 'SUCCEEDED'."""
    return send_request(node, executor, Path, 'follow_path',
                        lambda stamp: path_message(poses, frame, stamp), controller,
                        timeout, wait)


def parse_arguments(argv):
    """Parse ``X Y YAW [X Y YAW ...]`` and the common options."""
    parser = argparse.ArgumentParser(
        prog='send_path', description='Send a path of (x, y, yaw) poses to the swerve '
        'controller and wait until it accepts it (or, with --wait, reaches its end).')
    parser.add_argument('values', type=float, nargs='+', metavar='X Y YAW',
                        help='the poses, three numbers each (m, m, rad)')
    add_common_arguments(parser, 600.0)   # 2 in/s: 30 m take ten minutes
    options = parser.parse_args(argv)
    if len(options.values) % 3:
        parser.error(f'poses come as x y yaw triples: got {len(options.values)} numbers')
    if not all(math.isfinite(v) for v in options.values):
        parser.error('every number must be finite')
    options.poses = [tuple(options.values[k:k + 3]) for k in range(0, len(options.values), 3)]
    return options


def main(args=None):
    """Send one path; exit 0 when accepted (or reached with --wait), 1 refused, 2 no answer."""
    run_client(list(sys.argv if args is None else args), parse_arguments,
               lambda node, executor, o: send_path(node, executor, o.poses, o.frame,
                                                   o.controller, o.timeout, o.wait),
               'send_path', lambda o: f'path of {len(o.poses)} poses in {o.frame!r}')


if __name__ == '__main__':
    main()
