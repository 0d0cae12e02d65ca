"""
The time-optimal profile: limits kept along the whole trajectory, no slower than optimal.

Wheel speeds are computed here from the sampled reference by the rigid body written out in
the test; the optimum is an independent phase-plane computation (explicit Euler on a fine
grid, numeric derivatives, the velocity-limit curve by bisection), not the planner's.
"""

import math

from hypothesis import assume, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from strategies import geometries, poses

from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.motion.time_optimal import state_segments, TimeOptimalPlanner

PROPERTY = settings(max_examples=25, deadline=None)
PAPER_START, PAPER_GOAL = (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)


def wheel_speeds(geometry, q, q_dot):
    """Return |psi_i| (m, n) for states q and velocities q_dot (m, 3): eq. 3-8 and 11."""
    theta = q[:, 2]
    c, s = np.cos(theta), np.sin(theta)
    out = []
    for a, b in geometry.positions:
        arm_x, arm_y = c * a - s * b, s * a + c * b          # R(theta) p_i
        vx = q_dot[:, 0] - q_dot[:, 2] * arm_y                # + omega J R p_i
        vy = q_dot[:, 1] + q_dot[:, 2] * arm_x
        out.append(np.hypot(vx, vy) / geometry.wheel_radius)
    return np.array(out).T


def check_limits(geometry, trajectory, acceleration, samples=40000):
    """Sample finely; return (peak |psi| / Psi_max, peak |d|psi|/dt| / a)."""
    if trajectory.duration == 0.0:
        return 0.0, 0.0
    t = np.linspace(0.0, trajectory.duration, samples)
    q, q_dot = trajectory.sample(t)
    psi = wheel_speeds(geometry, q, q_dot)
    rate = np.abs(np.diff(psi, axis=0)) / np.diff(t)[:, None]
    peak_rate = float(np.max(rate)) / acceleration if acceleration else 0.0
    return float(np.max(psi)) / geometry.max_wheel_speed, peak_rate


def reference_duration(geometry, start, delta, acceleration, path_speed=None, n=6000):
    """
    Return the optimal rest-to-rest time along one line, computed independently.

    c_i(s) = |psi_i| per unit s_dot from the rigid body, c_i' by finite differences; with
    x = s_dot^2 the bounds are x c_i^2 <= Psi^2 and -a <= s_ddot c_i + x c_i' <= a. The
    velocity limit from acceleration is found by bisection on x (where the s_ddot interval
    is empty); the passes are explicit Euler in s.
    """
    s = np.linspace(0.0, 1.0, n + 1)
    q = start[None, :] + s[:, None] * delta[None, :]
    c = wheel_speeds(geometry, q, np.tile(delta, (n + 1, 1)))
    cp = np.gradient(c, s, axis=0)
    limit = geometry.max_wheel_speed ** 2 / np.max(c, axis=1) ** 2
    linear = math.hypot(delta[0], delta[1])
    if path_speed is not None and linear > 1e-100:   # a cap beyond any float otherwise
        limit = np.minimum(limit, (path_speed / linear) ** 2)
    live = c > 1e-9 * np.max(c)

    def bounds(x, j):
        cj, cpj = c[j][live[j]], cp[j][live[j]]
        return (np.max((-acceleration - x * cpj) / cj), np.min((acceleration - x * cpj) / cj))

    if acceleration is not None:
        for j in range(n + 1):
            low, high = 0.0, limit[j]
            lo, hi = bounds(high, j)
            if lo > hi:
                for _ in range(50):
                    mid = 0.5 * (low + high)
                    lo, hi = bounds(mid, j)
                    low, high = (mid, high) if lo <= hi else (low, mid)
                limit[j] = low
    limit[0] = limit[-1] = 0.0
    h = 1.0 / n
    x = limit.copy()
    if acceleration is not None:
        forward, backward = np.zeros(n + 1), np.zeros(n + 1)
        for j in range(n):
            forward[j + 1] = min(limit[j + 1],
                                 max(0.0, forward[j] + 2 * h * bounds(forward[j], j)[1]))
        for j in range(n, 0, -1):
            backward[j - 1] = min(limit[j - 1],
                                  max(0.0, backward[j] - 2 * h * bounds(backward[j], j)[0]))
        x = np.minimum(forward, backward)
    v = np.sqrt(x)
    return float(np.sum(2 * h / (v[:-1] + v[1:])))


def test_paper_scenario_psi_max_alone_takes_2_06_s():
    """The issue's 2.06 s, and the exact integral T = int max_i c_i(s) / Psi_max ds."""
    geometry = SwerveGeometry.paper_robot()
    trajectory = TimeOptimalPlanner(geometry, None).plan_goal(PAPER_START, PAPER_GOAL)
    s = np.linspace(0.0, 1.0, 200001)
    delta = np.array(PAPER_GOAL)
    c = wheel_speeds(geometry, s[:, None] * delta[None, :], np.tile(delta, (len(s), 1)))
    exact = float(np.trapezoid(np.max(c, axis=1), s)) / geometry.max_wheel_speed
    assert exact == pytest.approx(2.06, rel=0.01)
    assert trajectory.duration == pytest.approx(exact, rel=1e-3)
    assert trajectory.duration >= exact * (1.0 - 1e-6)


def test_paper_scenario_with_20_rad_s2_takes_2_56_s():
    geometry = SwerveGeometry.paper_robot()
    trajectory = TimeOptimalPlanner(geometry, 20.0).plan_goal(PAPER_START, PAPER_GOAL)
    assert trajectory.duration == pytest.approx(2.56, rel=0.01)
    reference = reference_duration(geometry, np.zeros(3), np.array(PAPER_GOAL), 20.0)
    assert trajectory.duration <= 1.01 * reference
    speed, rate = check_limits(geometry, trajectory, 20.0)
    assert speed <= 1.0 + 1e-5 and rate <= 1.0 + 1e-3
    assert speed > 0.999 and rate > 0.99   # both limits are used: it is time-optimal


@PROPERTY
@given(geometries(max_modules=6), poses(extent=2.0), poses(extent=2.0),
       st.floats(2.0, 100.0), st.one_of(st.none(), st.floats(0.05, 2.0)))
def test_random_goal_keeps_both_limits_and_is_no_slower_than_the_optimum(
        geometry, start, goal, acceleration, path_speed):
    planner = TimeOptimalPlanner(geometry, acceleration, path_speed=path_speed)
    waypoints = [(start.x, start.y, start.theta), (goal.x, goal.y, goal.theta)]
    trajectory = planner.plan(waypoints)
    segments = state_segments(waypoints)
    if not segments:
        assert trajectory.duration == 0.0
        return
    (q0, delta), = segments
    assume(np.linalg.norm(delta) > 1e-6)   # the reference's fine grid needs a real move
    speed, rate = check_limits(geometry, trajectory, acceleration)
    assert speed <= 1.0 + 1e-5
    assert rate <= 1.0 + 2e-3
    reference = reference_duration(geometry, q0, delta, acceleration, path_speed, n=3000)
    assert trajectory.duration <= 1.01 * reference
    assert trajectory.duration >= 0.99 * reference
    if path_speed is not None:
        t = np.linspace(0.0, trajectory.duration, 5000)
        _, q_dot = trajectory.sample(t)
        assert np.max(np.hypot(q_dot[:, 0], q_dot[:, 1])) <= path_speed * (1 + 1e-6)


@PROPERTY
@given(geometries(max_modules=5), st.lists(poses(extent=2.0), min_size=3, max_size=5))
def test_random_path_rests_at_corners_and_keeps_the_limits(geometry, points):
    waypoints = [(p.x, p.y, p.theta) for p in points]
    trajectory = TimeOptimalPlanner(geometry, 20.0).plan(waypoints)
    segments = state_segments(waypoints)
    assert len(trajectory.corner_times) == max(0, len(segments) - 1)
    for t in trajectory.corner_times:
        _, q_dot = trajectory.sample(t)
        assert np.allclose(q_dot, 0.0, atol=1e-9)
    speed, rate = check_limits(geometry, trajectory, 20.0)
    assert speed <= 1.0 + 1e-5 and rate <= 1.0 + 2e-3
    q_end, q_dot_end = trajectory.sample(trajectory.duration + 1.0)
    assert np.allclose(q_end[:2], waypoints[-1][:2], atol=1e-9)
    assert math.remainder(q_end[2] - waypoints[-1][2], 2 * math.pi) == pytest.approx(0, abs=1e-9)
    assert np.array_equal(q_dot_end, np.zeros(3))


def test_sampled_velocity_integrates_to_the_sampled_state():
    """q_r(t) - q_r(0) = integral of q_r_dot: positions and velocities agree."""
    geometry = SwerveGeometry.paper_robot()
    trajectory = TimeOptimalPlanner(geometry, 20.0).plan(
        [(0.0, 0.0, 3.0), (1.0, 0.5, -3.0), (0.0, 1.0, -2.0)])
    t = np.linspace(0.0, trajectory.duration, 200001)
    q, q_dot = trajectory.sample(t)
    travelled = np.concatenate((np.zeros((1, 3)), np.cumsum(
        0.5 * (q_dot[1:] + q_dot[:-1]) * np.diff(t)[:, None], axis=0)))
    unwrapped = q.copy()
    unwrapped[:, 2] = np.unwrap(q[:, 2])
    assert np.allclose(unwrapped - unwrapped[0], travelled, atol=1e-6)
    # From 3 rad to -3 rad is the short way, +0.283 rad through pi (not -6 rad); then
    # from -3 rad to -2 rad, +1 rad.
    first_corner = np.searchsorted(t, trajectory.corner_times[0])
    assert unwrapped[first_corner, 2] - 3.0 == pytest.approx(2 * math.pi - 6.0, abs=1e-6)
    assert unwrapped[-1, 2] - 3.0 == pytest.approx(2 * math.pi - 6.0 + 1.0, abs=1e-6)
    assert np.all(np.diff(unwrapped[:, 2]) >= -1e-12)


def test_path_at_survey_speed_runs_at_path_speed_and_rests_at_the_corner():
    """2 m straight, 90 degree corner, 1 m straight at 0.0508 m/s, a = 20 rad/s^2."""
    geometry = SwerveGeometry.paper_robot()
    speed = 0.0508
    trajectory = TimeOptimalPlanner(geometry, 20.0, path_speed=speed).plan(
        [(0.0, 0.0, 0.0), (2.0, 0.0, 0.0), (2.0, 1.0, 0.0)])
    # Each of four ramps between rest and 0.508 rad/s takes 0.0254 s and costs half of it.
    ramp = speed / geometry.wheel_radius / 20.0
    assert trajectory.duration == pytest.approx(3.0 / speed + 2.0 * ramp, abs=0.01)
    corner, = trajectory.corner_times
    t = np.linspace(0.0, trajectory.duration, 100001)
    _, q_dot = trajectory.sample(t)
    linear = np.hypot(q_dot[:, 0], q_dot[:, 1])
    straight = (np.abs(t - corner) > 2 * ramp) & (t > 2 * ramp) & \
        (t < trajectory.duration - 2 * ramp)
    assert np.allclose(linear[straight], speed, rtol=1e-9)
    assert np.allclose(q_dot[:, 2], 0.0)
    assert np.all(linear <= speed * (1 + 1e-9))
    q_corner, v_corner = trajectory.sample(corner)
    assert np.allclose(q_corner, (2.0, 0.0, 0.0), atol=1e-9)
    assert np.allclose(v_corner, 0.0, atol=1e-12)


def test_direction_at_rest_is_the_line_about_to_start():
    trajectory = TimeOptimalPlanner(SwerveGeometry.paper_robot(), 20.0).plan(
        [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 2.0, 0.5)])
    corner, = trajectory.corner_times
    assert np.allclose(trajectory.direction_at(0.0), (1.0, 0.0, 0.0))
    assert np.allclose(trajectory.direction_at(corner - 1e-6), (1.0, 0.0, 0.0))
    assert np.allclose(trajectory.direction_at(corner), (0.0, 2.0, 0.5))
    assert not np.any(trajectory.direction_at(trajectory.duration))


def test_collinear_waypoints_are_one_line_without_a_stop():
    geometry = SwerveGeometry.paper_robot()
    planner = TimeOptimalPlanner(geometry, 20.0)
    split = planner.plan([(0.0, 0.0, 0.0), (0.5, 0.5, 0.5), (1.0, 1.0, 1.0)])
    whole = planner.plan_goal(PAPER_START, PAPER_GOAL)
    assert split.corner_times == ()
    assert split.duration == pytest.approx(whole.duration, rel=1e-9)


def test_a_goal_at_the_start_is_an_empty_trajectory():
    trajectory = TimeOptimalPlanner(SwerveGeometry.paper_robot(), 20.0).plan_goal(
        (0.5, 0.5, 4.0), (0.5, 0.5, 4.0 - 2 * math.pi))
    assert trajectory.duration == 0.0
    q, q_dot = trajectory.sample(1.0)
    assert np.allclose(q, (0.5, 0.5, 4.0 - 2 * math.pi)) and not np.any(q_dot)


def test_bad_limits_and_waypoints_are_rejected():
    geometry = SwerveGeometry.paper_robot()
    with pytest.raises(ValueError, match='max_wheel_acceleration'):
        TimeOptimalPlanner(geometry, -1.0)
    with pytest.raises(ValueError, match='path_speed'):
        TimeOptimalPlanner(geometry, 20.0, path_speed=0.0)
    with pytest.raises(ValueError, match='finite'):
        TimeOptimalPlanner(geometry, 20.0).plan([(0.0, 0.0, 0.0), (math.nan, 0.0, 0.0)])
