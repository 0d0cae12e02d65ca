"""
Tracking a planned reference (feed-forward plus feedback), body-twist commands, paths.

The closed loop is integrated here as x_dot = u_tilde (eq. 22) and compared with the
error decay e(t) = e0 exp(-k_p t) that the law promises; the circle of a constant body
twist and the path rules are written out in the test.
"""

import math

import numpy as np
import pytest

from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.se2 import Pose2D
from swerve_icr_ros.motion.config import MotionConfig
from swerve_icr_ros.motion.paths import check_workspace, waypoints_from_poses
from swerve_icr_ros.motion.time_optimal import TimeOptimalPlanner
from swerve_icr_ros.motion.tracking import (
    BodyTwistCommand, master_input, ReferenceTracker, tracking_u_tilde)


def paper_trajectory():
    """Return the time-optimal reference of the paper's goal (1, 1, 1) from the origin."""
    planner = TimeOptimalPlanner(SwerveGeometry.paper_robot(), 20.0)
    return planner.plan_goal((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))


def test_closed_loop_from_an_offset_start_decays_with_kp():
    """
    The robot holds each command for dt: x_{k+1} = x_k + dt u_tilde_k (eq. 22 sampled).

    With the mean-velocity feed-forward the error is exactly the Euler step of
    e_dot = -k_p e: e_k = e0 (1 - k_p dt)^k, close to e0 exp(-k_p t).
    """
    trajectory = paper_trajectory()
    kp, dt = 4.0, 0.01
    tracker = ReferenceTracker(trajectory, kp)
    x = np.array([0.1, -0.05, 0.2])
    e0 = -x
    for k in range(int(4.0 / dt)):
        step = tracker.update(Pose2D(*x), stamp=100.0 + k * dt)
        assert np.allclose(step.error, e0 * (1.0 - kp * dt) ** k, atol=1e-9)
        assert np.allclose(step.error, e0 * math.exp(-kp * k * dt), atol=0.01 * 0.2)
        x = x + dt * step.u_tilde
    assert tracker.finished
    assert np.allclose(x, (1.0, 1.0, 1.0), atol=1e-9 + 0.2 * (1.0 - kp * dt) ** 400)


def test_a_robot_that_lags_as_modelled_stays_on_the_reference_and_never_passes_the_goal():
    """
    Drives with a first-order lag tau: v' = (u - v) / tau, x' = v, exact per held command.

    Started on the reference at rest, the robot is exactly where the tracker expects it
    (no error to correct); it approaches the goal monotonically along the line and ends
    within 1 mm, where the plan's end time alone would leave it centimetres short.
    """
    trajectory = paper_trajectory()
    tau, dt = 0.1, 0.01
    tracker = ReferenceTracker(trajectory, 5.0, drive_lag=tau)
    x, v = np.zeros(3), np.zeros(3)
    decay = math.exp(-dt / tau)
    progress = []
    for k in range(int((trajectory.duration + 1.0) / dt)):
        step = tracker.update(Pose2D(*x), stamp=k * dt)
        assert np.allclose(step.error, 0.0, atol=1e-9)
        u = step.u_tilde
        x, v = x + u * dt + (v - u) * tau * (1.0 - decay), u + (v - u) * decay
        progress.append(float(np.dot(x, (1.0, 1.0, 1.0))) / 3.0)
        if abs((k + 1) * dt - trajectory.duration) < dt / 2:
            short = 1.0 - progress[-1]
    assert short > 0.005                       # the lag: behind when the plan has ended
    assert np.all(np.diff(progress) >= -1e-12) and max(progress) <= 1.0 + 1e-12
    assert np.allclose(x, (1.0, 1.0, 1.0), atol=1e-3)


def test_the_feed_forward_adds_up_to_the_reference_displacement_at_any_rate():
    trajectory = paper_trajectory()
    tracker = ReferenceTracker(trajectory, 1.0)
    rates = np.random.default_rng(3).uniform(0.0, 1.0, 2000)
    total = np.zeros(3)
    for k, rate in enumerate(rates):
        step = tracker.update(Pose2D(0.0, 0.0, 0.0), stamp=0.005 * k, rate=float(rate))
        total += step.reference_velocity * 0.005
    planned, _ = trajectory.sample(tracker.time)
    # Every command but the last has been held for its period.
    assert np.allclose(total - step.reference_velocity * 0.005, planned, atol=1e-12)


def test_the_reference_advances_with_stamps_and_rate_only():
    trajectory = paper_trajectory()
    tracker = ReferenceTracker(trajectory, 1.0)
    pose = Pose2D(0.0, 0.0, 0.0)
    assert tracker.update(pose, 50.0).time == 0.0          # the first stamp is the origin
    assert tracker.update(pose, 50.5).time == 0.0          # the first interval waits
    assert tracker.update(pose, 51.0).time == pytest.approx(0.5)
    assert tracker.update(pose, 51.0).time == pytest.approx(0.5)   # a repeated stamp
    assert tracker.update(pose, 50.9).time == pytest.approx(0.5)   # an older one
    step = tracker.update(pose, 52.0, rate=0.0)             # steers not aligned: wait
    assert step.time == pytest.approx(1.5) and not np.any(step.reference_velocity)
    step = tracker.update(pose, 53.0, rate=0.5)
    assert step.time == pytest.approx(1.5)                  # the last interval ran at 0
    step = tracker.update(pose, 54.0, rate=0.5)
    assert step.time == pytest.approx(2.0)
    # Feed-forward: the mean velocity over the next period (1 s at half rate: to t = 2.5).
    now, _ = trajectory.sample(2.0)
    ahead, _ = trajectory.sample(2.5)
    assert np.allclose(step.reference_velocity, (ahead - now) / 1.0)
    assert tracker.update(pose, 1000.0).time == trajectory.duration


def test_the_law_is_feedforward_plus_kp_times_the_wrapped_error():
    pose = Pose2D(1.0, 2.0, math.pi - 0.01)
    u_tilde = tracking_u_tilde((1.5, 1.0, -math.pi + 0.01), (0.1, 0.2, 0.3), pose, 2.0)
    assert np.allclose(u_tilde, (0.1 + 2.0 * 0.5, 0.2 - 2.0, 0.3 + 2.0 * 0.02))


def test_master_input_inverts_g():
    """x_dot = G u (eq. 14, 20) with (g_x, g_y) = -J R(theta) p_m, written out here."""
    geometry = SwerveGeometry.paper_robot()
    theta = 0.7
    u = master_input(geometry, (0.3, -0.2, 0.5), theta)
    a, b = geometry.positions[geometry.master]
    gx = a * math.sin(theta) + b * math.cos(theta)
    gy = b * math.sin(theta) - a * math.cos(theta)
    assert np.allclose((u[0] + gx * u[2], u[1] + gy * u[2], u[2]), (0.3, -0.2, 0.5))


def test_a_constant_body_twist_drives_a_circle():
    """(v, 0, omega) from the origin: x = v/omega sin(omega t), y = v/omega (1 - cos)."""
    command = BodyTwistCommand(0.3, 0.0, 0.5)
    x, dt = np.zeros(3), 1e-4
    for _ in range(int(2.0 / dt)):
        x = x + dt * command.u_tilde(x[2])
    radius = 0.3 / 0.5
    assert np.allclose(x, (radius * math.sin(1.0), radius * (1.0 - math.cos(1.0)), 1.0),
                       atol=1e-4)
    assert np.allclose(BodyTwistCommand(1.0, 0.5, 0.2).u_tilde(math.pi / 2), (-0.5, 1.0, 0.2))


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_a_twist_that_is_not_finite_is_rejected(bad):
    with pytest.raises(ValueError, match='vy'):
        BodyTwistCommand(0.0, bad, 0.0)


def test_path_headings_turn_the_short_way_and_the_start_is_prepended():
    points = waypoints_from_poses([(1.0, 0.0, 3.0), (2.0, 0.0, -3.0), (2.0, 1.0, 3.0)],
                                  start=Pose2D(0.0, 0.0, 0.0))
    short = 2 * math.pi - 6.0
    assert np.allclose(points, [(0.0, 0.0, 0.0), (1.0, 0.0, 3.0), (2.0, 0.0, 3.0 + short),
                                (2.0, 1.0, 3.0)])
    same = waypoints_from_poses([Pose2D(0.0, 0.0, 0.0), Pose2D(1.0, 0.0, 0.0)],
                                start=Pose2D(0.0, 0.0, 2 * math.pi))
    assert len(same) == 2


@pytest.mark.parametrize('poses, problem', [
    ([], 'empty'),
    ([(0.0, 0.0, 0.0), (math.nan, 1.0, 0.0)], 'pose 1 is not finite'),
    ([(0.0, 0.0, 0.0), (1.0, 0.0, math.inf)], 'pose 1 is not finite'),
    ([(0.0, 0.0, 0.0), (1.0, 0.0, 0.5), (1.0, 0.0, 0.5)], 'poses 1 and 2 are the same'),
])
def test_bad_paths_are_rejected_naming_the_problem(poses, problem):
    with pytest.raises(ValueError, match=problem):
        waypoints_from_poses(poses)


def test_a_turn_in_place_is_a_valid_path_step():
    points = waypoints_from_poses([(0.0, 0.0, 0.0), (0.0, 0.0, 1.0)])
    trajectory = TimeOptimalPlanner(SwerveGeometry.paper_robot(), 20.0).plan(points)
    assert trajectory.duration > 0.0
    assert np.allclose(trajectory.end, (0.0, 0.0, 1.0))


def test_workspace_names_the_first_waypoint_outside():
    points = waypoints_from_poses([(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (3.0, 0.0, 0.0)])
    check_workspace(points, (-1.0, -1.0, 3.0, 1.0))
    with pytest.raises(ValueError, match='waypoint 2'):
        check_workspace(points, (-1.0, -1.0, 2.0, 1.0))


def test_motion_config_defaults_and_validation():
    config = MotionConfig()
    assert (config.max_wheel_acceleration, config.motion_profile, config.path_speed) == \
        (20.0, 'time_optimal', 0.0508)
    with pytest.raises(ValueError, match='motion_profile'):
        MotionConfig(motion_profile='fast')
    with pytest.raises(ValueError, match='path_speed'):
        MotionConfig(path_speed=0.0)
