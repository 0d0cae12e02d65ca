"""
Requests through the nodes over real topics: cancel, bad paths and twists, their statuses.

Same rig as test_motion_nodes.py (controller and lockstep simulation in one executor,
simulated time, default lags). A refused request is ABORTED on ``~/goal_status`` with its
reason in the controller's log (/rosout), and the robot goes on with what it was doing.
"""

import math

from geometry_msgs.msg import Twist
from motion_topics import (A_MAX, ABORTED, answered_commands, assert_within_wheel_limits,
                           CANCELED, DT, EXECUTING, SUCCEEDED)
from nav_msgs.msg import Path
import numpy as np

from swerve_icr_ros.nodes.send_goal import goal_message
from test_motion_nodes import motion, pose_error  # noqa: F401 (motion is a fixture)

GOAL = (1.0, 1.0, 1.0)


def test_cancel_decelerates_within_the_limits(motion, probe):  # noqa: F811
    """~/cancel mid-goal: CANCELED, the wheels slow at most at a_max, the robot rests."""
    rig = motion()
    stamp = rig.send_goal(*GOAL)
    rig.wait_status(stamp, EXECUTING)
    rig.run_until(rig.sim_time() + 1.0)
    t_cancel = rig.sim_time()
    response = rig.cancel()
    assert response.success and response.message == 'canceled'
    rig.wait_status(stamp, CANCELED)
    rig.run_until(t_cancel + 2.0)
    t, _, drive = answered_commands(probe, t_cancel - 0.2)
    fastest = np.abs(drive[t <= t_cancel]).max()
    assert fastest > 5.0   # it was driving fast
    # From the fastest wheel's speed to zero at a_max, one tick of slack for the cycle the
    # cancel lands in: then every wheel is commanded zero.
    moving = np.any(drive != 0.0, axis=1)
    assert not moving[t >= t_cancel + fastest / A_MAX + 2 * DT].any()
    assert moving[t <= t_cancel + 0.5 * fastest / A_MAX].all()   # no immediate stop
    still = [p for s, p in probe.truth if s >= t_cancel + 1.5]
    assert np.abs(np.array(still) - still[0]).max() < 1e-4
    assert rig.cancel().success is False   # nothing left to cancel
    assert_within_wheel_limits(probe)


def path_with(rig, poses, frame='odom', pose_frames=None) -> float:
    """Publish a Path of (x, y, yaw) poses; return its stamp (s)."""
    stamp = rig.now()
    msg = Path()
    msg.header.frame_id, msg.header.stamp = frame, stamp
    frames = pose_frames or [frame] * len(poses)
    msg.poses = [goal_message(x, y, yaw, f, stamp) for (x, y, yaw), f in zip(poses, frames)]
    rig.path_pub.publish(msg)
    return stamp.sec + stamp.nanosec * 1e-9


def raw_twist(rig, vx, vy, omega) -> None:
    """Publish a Twist as given (NaN and inf included)."""
    msg = Twist()
    msg.linear.x, msg.linear.y, msg.angular.z = vx, vy, omega
    rig.twist_pub.publish(msg)


BAD_PATHS = [
    ([], 'odom', None, 'path is empty'),
    ([(0.5, 0.0, 0.0), (math.nan, 0.2, 0.0)], 'odom', None, 'path pose 1 is not finite'),
    ([(0.5, 0.0, 0.0)], 'map', None, "path frame 'map'"),
    ([(0.5, 0.0, 0.0), (0.5, 0.5, 0.0)], 'odom', ['odom', 'base_link'],
     "path frame 'base_link'"),
    ([(0.5, 0.0, 0.0), (80.0, 0.0, 0.0)], 'odom', None, 'path pose 1 (80, 0) is outside'),
]


def test_bad_requests_are_refused_and_the_goal_goes_on(motion, probe):  # noqa: F811
    """Bad paths and twists during a goal: ABORTED with a reason; the goal still arrives."""
    rig = motion()
    stamp = rig.send_goal(*GOAL)
    rig.wait_status(stamp, EXECUTING)
    rig.run_until(rig.sim_time() + 0.5)
    for poses, frame, frames, reason in BAD_PATHS:
        bad = path_with(rig, poses, frame, frames)
        rig.spin(lambda: rig.status_of(bad) == [ABORTED], 10.0, f'refusal: {reason}')
        rig.spin(lambda: rig.logged(reason), 10.0, f'the reason {reason!r} in the log')
        assert rig.status_of(stamp)[-1] == EXECUTING   # the goal goes on
    for twist in ((math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (0.1, 0.0, -math.inf)):
        raw_twist(rig, *twist)
    rig.spin(lambda: (probe.status('swerve_controller') or {}).get('rejected_cmd_vel')
             == '3', 10.0, 'three rejected twists')
    # The log is throttled to one line a second: the first refusal names its reason.
    assert rig.logged('rejected cmd_vel: cmd_vel vx must be a finite number, got nan')
    assert rig.status_of(stamp)[-1] == EXECUTING   # a refused twist preempts nothing
    rig.wait_status(stamp, SUCCEEDED)
    rig.wait_at_rest()
    e = pose_error(GOAL, probe.truth[-1][1])
    assert math.hypot(e[0], e[1]) <= 1e-3 and abs(e[2]) <= 1e-3
    assert_within_wheel_limits(probe)


def test_bad_requests_at_rest_leave_the_robot_still(motion, probe):  # noqa: F811
    """At rest, refused paths and twists move no wheel: every command is zero drive."""
    rig = motion()
    t0 = rig.sim_time()
    for poses, frame, frames, reason in BAD_PATHS:
        bad = path_with(rig, poses, frame, frames)
        rig.spin(lambda: rig.status_of(bad) == [ABORTED], 10.0, f'refusal: {reason}')
    raw_twist(rig, math.nan, math.nan, math.nan)
    rig.run_until(rig.sim_time() + 0.5)
    t, _, drive = answered_commands(probe, t0)
    assert len(t) > 20 and not np.any(drive)
    assert np.abs(np.array([p for _, p in probe.truth])).max() < 1e-9
    assert (probe.status('swerve_controller') or {}).get('mode') == 'idle'


def test_a_new_path_preempts_a_goal(motion, probe):  # noqa: F811
    """A path during a goal: the goal ABORTED ('preempted by a new path'), the path ends."""
    rig = motion(path_speed=0.2)
    first = rig.send_goal(*GOAL)
    rig.wait_status(first, EXECUTING)
    rig.run_until(rig.sim_time() + 0.7)
    end = (0.3, 0.1, 0.2)
    stamp = rig.send_path([(0.4, 0.3, 0.0), end])
    # ~/goal_status carries the newest request only: the old goal's end is in the log.
    rig.spin(lambda: rig.logged('goal ABORTED: preempted by a new path'), 10.0, 'the reason')
    rig.wait_status(stamp, SUCCEEDED)
    seen = rig.status_of(stamp)
    assert EXECUTING in seen and seen == sorted(seen)
    rig.wait_at_rest()
    e = pose_error(end, probe.truth[-1][1])
    assert math.hypot(e[0], e[1]) <= 1e-3 and abs(e[2]) <= 1e-3
    assert_within_wheel_limits(probe)
