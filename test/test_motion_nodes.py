"""
Motion through the nodes over real topics: goals, a path, cmd_vel, preemption, in sim time.

The controller and the lockstep simulation (default lags: steer 0.05 s and 6 rad/s, drive
0.1 s) run in one executor with a probe; every time here is the simulation's (ticks x dt),
so nothing depends on the machine's load. Each test also checks every command it caused
against Psi_max and max_wheel_acceleration x dt.
"""

import math

from motion_topics import (A_MAX, ABORTED, answered_commands, assert_within_wheel_limits,
                           body_twists, DT, EXECUTING, FAST, MotionProbe, PAPER,
                           rigid_about_master, SUCCEEDED)
import numpy as np
import pytest

from swerve_icr_ros.nodes.controller_node import ControllerNode
from swerve_icr_ros.nodes.sim_hardware_node import SimHardwareNode

GOAL = np.array([1.0, 1.0, 1.0])


@pytest.fixture
def motion(make_node, probe, executor):
    """Return f(**controller parameters): start the sim and controller; a MotionProbe."""
    def start(**controller):
        rig = MotionProbe(probe, executor)
        make_node(SimHardwareNode, **FAST)
        make_node(ControllerNode, **controller)
        rig.spin(lambda: len(probe.truth) > 5 and len(rig.control) > 5, 20.0,
                 'a running loop')
        return rig
    return start


def pose_error(target, pose):
    """Return target - pose with the heading wrapped."""
    e = np.asarray(target, float) - np.asarray(pose, float)
    e[2] = math.remainder(e[2], 2.0 * math.pi)
    return e


def test_time_optimal_goal_arrives_to_the_millimetre(motion, probe):
    """Default profile, default lags: SUCCEEDED, within 1 mm / 1 mrad, u rigid, in limits."""
    rig = motion()
    stamp = rig.send_goal(*GOAL)
    rig.wait_status(stamp, SUCCEEDED)
    reached = rig.sim_time()
    rig.run_until(reached + 2.5)
    seen = rig.status_of(stamp)
    assert EXECUTING in seen and seen == sorted(seen), seen   # ACCEPTED -> EXECUTING -> ...
    # SUCCEEDED inside the 5 mm tolerances; the feedback then settles on the goal (at
    # most 5 / k_p = 1.7 s) and the robot comes to rest there.
    settled = [p for t, p in probe.truth if t >= reached + 1.7]
    for pose in settled:
        e = pose_error(GOAL, pose)
        assert math.hypot(e[0], e[1]) <= 1e-3 and abs(e[2]) <= 1e-3, e
    assert np.abs(np.array(settled) - settled[-1]).max() < 1e-4
    t, drive = assert_within_wheel_limits(probe)
    assert np.abs(drive).max() > 0.9 * PAPER.max_wheel_speed   # time-optimal: the bound used
    # ~/control is u of the same odometry: the wheels are one rigid motion about the master.
    odometry = {s.header.stamp.sec + s.header.stamp.nanosec * 1e-9: s
                for s in probe.odometry}
    _, steer, drive = answered_commands(probe)
    checked = 0
    for k, s in enumerate(t):
        if s in rig.control and s in odometry and np.all(np.abs(drive[k]) > 0.1):
            q = odometry[s].pose.pose.orientation
            theta = 2.0 * math.atan2(q.z, q.w)
            assert rigid_about_master(rig.control[s], theta, steer[k], drive[k]) < 1e-9
            checked += 1
    assert checked > 100
    # A subscriber that joins late still learns the goal's fate (transient local).
    late = MotionProbe(probe, rig.executor)
    rig.spin(lambda: late.status_of(stamp) == [SUCCEEDED], 10.0, 'the late status')


def straight_parts(segments, truth, margin):
    """
    Yield (t, pose, segment index, along, across) of truth samples on a segment's middle.

    Along and across are measured from the segment's start in its own direction; a
    sample within ``margin`` (m, along) of either end belongs to no straight part.
    """
    for t, pose in truth:
        for k, (a, b) in enumerate(segments):
            a, b = np.asarray(a, float), np.asarray(b, float)
            length = np.linalg.norm(b - a)
            direction = (b - a) / length
            d = pose[:2] - a
            along = float(d @ direction)
            across = float(direction[0] * d[1] - direction[1] * d[0])
            if margin <= along <= length - margin and abs(across) < 0.05:
                yield t, pose, k, along, across


def test_path_with_a_corner(motion, probe):
    """
    A straight, a 90 deg corner, a straight: cross-track, speed, heading, final error.

    The issue's path (2 m, corner, 1 m at 2 in/s) takes a minute of simulated time; here
    0.5 m and 0.3 m at 0.1 m/s (twice the survey speed, so the lags weigh more). The
    demo drives the survey speed.
    """
    speed = 0.1
    rig = motion(path_speed=speed)
    corner, end = (0.5, 0.0), (0.5, 0.3)
    stamp = rig.send_path([(corner[0], corner[1], 0.0), (end[0], end[1], 0.0)])
    rig.wait_status(stamp, SUCCEEDED)
    rig.run_until(rig.sim_time() + 0.5)
    # Leave out what the corner's deceleration and acceleration take: v^2 / (2 a) at the
    # chassis (a = r a_max) plus the tracking's settling, 2 / k_p s at the speed.
    margin = speed ** 2 / (2.0 * PAPER.wheel_radius * A_MAX) + 2.0 / 3.0 * speed
    samples = list(straight_parts([((0.0, 0.0), corner), (corner, end)], probe.truth, margin))
    assert {k for _, _, k, _, _ in samples} == {0, 1}
    across = np.array([s[4] for s in samples])
    print(f'\ncross-track RMS {1e3 * np.sqrt(np.mean(across ** 2)):.3f} mm, peak '
          f'{1e3 * np.abs(across).max():.3f} mm over {len(samples)} samples')
    assert np.sqrt(np.mean(across ** 2)) <= 1e-3
    assert np.abs(across).max() <= 2e-3
    assert max(abs(s[1][2]) for s in samples) <= 2e-3   # every pose's heading is 0
    times = np.array([s[0] for s in samples])
    for k in (0, 1):
        on = np.array([s[2] == k for s in samples])
        twist = body_twists(probe, times[on].min(), times[on].max())
        ground = np.hypot(twist[:, 0], twist[:, 1])
        assert np.all(np.abs(ground / speed - 1.0) <= 0.02), (k, ground.min(), ground.max())
    final = pose_error((end[0], end[1], 0.0), probe.truth[-1][1])
    assert math.hypot(final[0], final[1]) <= 1e-3 and abs(final[2]) <= 1e-3
    assert_within_wheel_limits(probe)


def test_cmd_vel_twist_and_its_timeout(motion, probe):
    """(0.3 m/s, 0.1 m/s, 0.2 rad/s) is driven within 2 %; rest after timeout + deceleration."""
    twist = np.array([0.3, 0.1, 0.2])
    rig = motion()
    sender = rig.twist_sender(twist)
    t_start = rig.sim_time()
    rig.run_until(t_start + 3.0, step=sender)
    t_last = sender.state['last']
    measured = body_twists(probe, t_start + 2.0, t_last)
    assert np.all(np.abs(measured - twist) <= 0.02 * np.abs(twist)), (
        measured.min(axis=0), measured.max(axis=0))
    # Uniform deceleration of the chassis: every |psi_i| falls at most at a_max, the
    # fastest wheel sets the time.
    timeout = 0.5
    t, _, drive = answered_commands(probe, t_start + 2.0)
    deceleration = np.abs(drive[t <= t_last]).max() / A_MAX
    rig.run_until(t_last + timeout + deceleration + 1.0)
    t, _, drive = answered_commands(probe, t_last)
    moving = np.any(np.abs(drive) > 0.0, axis=1)
    assert moving[t <= t_last + timeout - DT].all()          # not before the timeout
    assert not moving[t >= t_last + timeout + deceleration + 2 * DT].any()
    still = [p for s, p in probe.truth if s >= t_last + timeout + deceleration + 0.6]
    assert np.abs(np.array(still) - still[0]).max() < 1e-4   # the lagging drives stopped too
    assert_within_wheel_limits(probe)


def test_cmd_vel_preempts_a_goal_and_a_goal_takes_over(motion, probe):
    """ABORTED 'preempted by cmd_vel'; then a goal from velocity mode arrives; in limits."""
    rig = motion()
    first = rig.send_goal(*GOAL)
    rig.wait_status(first, EXECUTING)
    rig.run_until(rig.sim_time() + 0.8)
    sender = rig.twist_sender((0.1, 0.0, -0.1))
    rig.wait_status(first, ABORTED, step=sender)
    rig.spin(lambda: (probe.status('swerve_controller') or {}).get('goal_reason')
             == 'preempted by cmd_vel', 10.0, 'the reason in /diagnostics', sender)
    assert rig.logged('goal ABORTED: preempted by cmd_vel')
    rig.spin(lambda: probe.status('swerve_controller')['mode'] == 'velocity', 10.0,
             'velocity mode', sender)
    rig.run_until(rig.sim_time() + 0.5, step=sender)
    second = np.array([0.5, -0.3, -0.5])
    stamp = rig.send_goal(*second)
    rig.wait_status(stamp, SUCCEEDED)
    rig.wait_at_rest()   # settled on the goal first (SUCCEEDED is inside 5 mm)
    e = pose_error(second, probe.truth[-1][1])
    assert math.hypot(e[0], e[1]) <= 1e-3 and abs(e[2]) <= 1e-3
    assert_within_wheel_limits(probe)


def test_cmd_vel_stamped(motion, probe):
    """With cmd_vel_stamped, geometry_msgs/TwistStamped drives the same body twist."""
    from geometry_msgs.msg import TwistStamped
    twist = np.array([-0.2, 0.15, -0.3])
    rig = motion(cmd_vel_stamped=True)
    publisher = probe.node.create_publisher(TwistStamped, 'cmd_vel', 10)
    sent = {'next': -math.inf}

    def send():
        if rig.sim_time() >= sent['next']:
            msg = TwistStamped()
            msg.header.stamp, msg.header.frame_id = rig.now(), 'base_link'
            msg.twist.linear.x, msg.twist.linear.y = twist[0], twist[1]
            msg.twist.angular.z = twist[2]
            publisher.publish(msg)
            sent['next'] = rig.sim_time() + 0.1
    t_start = rig.sim_time()
    rig.run_until(t_start + 2.0, step=send)
    measured = body_twists(probe, t_start + 1.2, t_start + 2.0)
    assert np.all(np.abs(measured - twist) <= 0.02 * np.abs(twist)), (
        measured.min(axis=0), measured.max(axis=0))
    assert_within_wheel_limits(probe)
