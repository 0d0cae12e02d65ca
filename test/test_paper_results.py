"""The paper's numbers: the k_p bound 0.4714, tau = 2.12 s, and the eq. 26 erratum."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from strategies import geometries, poses

from swerve_icr_ros.core.controller import (
    ControllerConfig, exact_kp_bound, MasterSlaveController, paper_kp_bound)
from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.plant import PlantConfig, SwervePlant
from swerve_icr_ros.core.se2 import Pose2D

GEOMETRY = SwerveGeometry.paper_robot()
START = Pose2D(0.0, 0.0, 0.0)
GOAL = Pose2D(1.0, 1.0, 1.0)
PSI_MAX = 10.0


def run_closed_loop(kp, dt, duration, desaturate=False):
    """Drive the ideal plant (no lags) from START to GOAL; return times, states, commands."""
    controller = MasterSlaveController(GEOMETRY, ControllerConfig(kp=kp, desaturate=desaturate,
                                                                  position_tolerance=0.0,
                                                                  yaw_tolerance=0.0))
    controller.set_goal(GOAL, START)
    robot = SwervePlant(GEOMETRY, PlantConfig.ideal(), START)
    times, states, commands, speeds = [0.0], [START.as_array()], [], []
    for _ in range(int(round(duration / dt))):
        out = controller.update(robot.pose)
        robot.command(out.steer_angles, out.drive_speeds)
        robot.step(dt)
        times.append(robot.time)
        states.append(robot.pose.as_array())
        commands.append(np.abs(out.drive_speeds))
        speeds.append(np.abs(robot.drive_speeds))
    return np.array(times), np.array(states), np.array(commands), np.array(speeds)


def test_paper_kp_bound_is_0_4714():
    """Eq. 29-30 for d = (1, 1, 1), r Psi_max = 1 m/s: min(1/sqrt 3, 1/sqrt 4.5) = 0.4714."""
    kp = paper_kp_bound([1.0, 1.0, 1.0], 0.1, PSI_MAX)
    assert kp == pytest.approx(0.4714, abs=1e-4)
    assert kp == pytest.approx(1.0 / math.sqrt(4.5), rel=1e-12)
    # Eq. 29 alone would allow 1/sqrt(3) = 0.577: the lower (eq. 30) must be the one used.
    assert kp < 1.0 / math.sqrt(3.0) - 0.1


def test_exact_kp_bound_is_0_4714_for_the_paper_case():
    """
    The exact bound agrees with the paper: the slave at (+0.5, -0.5) saturates at once.

    At theta = 0 eq. 7 gives m_dot_3 = k_p (1 + 0.5, 1 + 0.5), |m_dot_3| = 2.1213 k_p <= 1.
    """
    kp = exact_kp_bound(GEOMETRY, START, GOAL)
    assert kp == pytest.approx(0.4714, abs=1e-4)
    assert kp == pytest.approx(1.0 / math.hypot(1.5, 1.5), rel=1e-9)


def test_with_the_exact_bound_the_wheels_just_reach_psi_max():
    """
    At k_p = the exact bound the fastest wheel reaches Psi_max within 0.1 %, never above.

    Desaturation is off, so only the gain keeps the wheels within eq. 24.
    """
    kp = exact_kp_bound(GEOMETRY, START, GOAL)
    _, _, commands, speeds = run_closed_loop(kp, dt=0.004, duration=10.0)
    assert np.max(commands) <= PSI_MAX * (1.0 + 1e-9)
    assert np.max(speeds) >= PSI_MAX * (1.0 - 1e-3)
    fastest_module = np.unravel_index(np.argmax(commands), commands.shape)[1]
    assert GEOMETRY.names[fastest_module] == 'front_right'
    # 10 % more gain would break eq. 24 at the start.
    _, _, faster, _ = run_closed_loop(1.1 * kp, dt=0.002, duration=0.01)
    assert np.max(faster) > PSI_MAX * 1.05


def brute_force_kp_bound(geometry, start, goal, samples=20001, turn=None):
    """
    Return r Psi_max / max over s in (0, 1] and i of s |m_dot_i(theta(s))| / k_p.

    Along the closed loop x_dot = u_tilde = k_p e0 s, theta(s) = theta_d - e0_theta s. The
    module velocity per unit gain is eq. 5-8 generalized to a module at (a, b):
    (e_x - e_theta (a sin + b cos), e_y + e_theta (a cos - b sin)), times s.
    """
    if turn is None:
        turn = math.remainder(goal.theta - start.theta, 2.0 * math.pi)
    e0 = np.array([goal.x - start.x, goal.y - start.y, turn])
    s = np.linspace(0.0, 1.0, samples)[1:]
    theta = goal.theta - e0[2] * s
    sin, cos = np.sin(theta), np.cos(theta)
    worst = 0.0
    for a, b in geometry.positions:
        vx = e0[0] - e0[2] * (a * sin + b * cos)
        vy = e0[1] + e0[2] * (a * cos - b * sin)
        worst = max(worst, float(np.max(s * np.hypot(vx, vy))))
    return geometry.wheel_radius * geometry.max_wheel_speed / worst


@settings(max_examples=80, deadline=None)
@given(geometries(), poses(extent=2.0), poses(extent=2.0))
def test_exact_kp_bound_matches_an_independent_brute_force(geometry, start, goal):
    """exact_kp_bound equals a dense-grid maximization written from eq. 5-8, any robot."""
    if math.hypot(goal.x - start.x, goal.y - start.y) + abs(goal.theta - start.theta) < 1e-3:
        return
    turn = math.remainder(goal.theta - start.theta, 2.0 * math.pi)
    if abs(turn) > math.pi - 1e-9:
        # A half turn is as short either way round; each way has its own bound.
        expected = [brute_force_kp_bound(geometry, start, goal, turn=math.pi),
                    brute_force_kp_bound(geometry, start, goal, turn=-math.pi)]
    else:
        expected = [brute_force_kp_bound(geometry, start, goal)]
    bound = exact_kp_bound(geometry, start, goal)
    assert any(bound == pytest.approx(value, rel=1e-5) for value in expected)


def test_exact_kp_bound_finds_an_interior_maximum():
    """
    A case whose worst wheel speed comes mid-way (s ~ 0.92), not at the start.

    Modules at (+-1, 0), e0 = (-2, 0, -3): the turn swings the lever J R p_i towards the
    translation, so the wheel speed grows faster than s shrinks for a while. The bound
    must be below the one from the start alone, and agree with the brute force.
    """
    geometry = SwerveGeometry(('a', 'b'), np.array([[1.0, 0.0], [-1.0, 0.0]]), 0.1, 10.0)
    start, goal = Pose2D(0.0, 0.0, 0.0), Pose2D(-2.0, 0.0, -3.0)
    expected = brute_force_kp_bound(geometry, start, goal)
    # At s = 1 (theta = 0) eq. 5-8 give m_dot = (-2, 0) + (-3) (-b, a): (-2, -3) and (-2, 3).
    at_start = 1.0 / math.hypot(2.0, 3.0)
    assert expected < at_start / 1.01
    assert exact_kp_bound(geometry, start, goal) == pytest.approx(expected, rel=1e-6)


def test_exact_bound_holds_in_closed_loop_when_the_worst_point_is_mid_way():
    """
    The interior-maximum case, driven: the fastest wheel peaks at t > 0 at Psi_max.

    Ideal plant, k_p = the exact bound, no desaturation, 2 ms steps: the peak comes at
    about 0.32 s (s ~ 0.92) and lies within 0.1 % of Psi_max (the sampled path leaves the
    continuous one by O(dt)).
    """
    geometry = SwerveGeometry(('a', 'b'), np.array([[1.0, 0.0], [-1.0, 0.0]]), 0.1, 10.0)
    start, goal = Pose2D(0.0, 0.0, 0.0), Pose2D(-2.0, 0.0, -3.0)
    kp = exact_kp_bound(geometry, start, goal)
    controller = MasterSlaveController(geometry, ControllerConfig(
        kp=kp, desaturate=False, position_tolerance=0.0, yaw_tolerance=0.0))
    controller.set_goal(goal, start)
    robot = SwervePlant(geometry, PlantConfig.ideal(), start)
    peaks = []
    for _ in range(750):
        out = controller.update(robot.pose)
        peaks.append(np.max(np.abs(out.drive_speeds)))
        robot.command(out.steer_angles, out.drive_speeds)
        robot.step(0.002)
    peaks = np.array(peaks)
    assert peaks[0] < 0.99 * PSI_MAX
    assert 0.2 < 0.002 * int(np.argmax(peaks)) < 0.5
    assert np.max(peaks) == pytest.approx(PSI_MAX, rel=1e-3)


def crossing_time(times, values, level):
    """Return the first time ``values`` reaches ``level``, linearly interpolated."""
    k = int(np.argmax(values >= level))
    assert values[k] >= level and k > 0
    t0, t1, v0, v1 = times[k - 1], times[k], values[k - 1], values[k]
    return t0 + (level - v0) * (t1 - t0) / (v1 - v0)


def test_closed_loop_has_tau_2_12_s_no_overshoot_and_no_saturation():
    """
    Eq. 22-23: every state reaches 63.2 % at tau = 1/k_p = 2.12 s, never overshoots.

    The ideal plant (no lags) with k_p = 0.4714; every wheel speed stays <= Psi_max.
    """
    kp = paper_kp_bound([1.0, 1.0, 1.0], 0.1, PSI_MAX)
    times, states, commands, _ = run_closed_loop(kp, dt=0.005, duration=15.0)
    level = 1.0 - math.exp(-1.0)
    for k in range(3):
        tau = crossing_time(times, states[:, k], level)
        assert tau == pytest.approx(2.12, rel=0.02)
        assert np.all(states[:, k] <= 1.0 + 1e-9)
        assert np.all(np.diff(states[:, k]) >= -1e-9)
    assert states[-1] == pytest.approx([1.0, 1.0, 1.0], abs=2e-3)
    assert np.max(commands) <= PSI_MAX * (1.0 + 1e-9)


def test_wheel_speeds_fall_monotonically_and_steer_angles_change_smoothly():
    """
    Fig. 6-7: every drive speed decreases monotonically, every steer angle moves smoothly.

    On the ideal plant at k_p = 0.4714 and 5 ms steps: no wheel speeds up, no steer angle
    jumps by more than 10 mrad in a step (no flip, no wrap), and the whole robot never
    reverses its wheels.
    """
    controller = MasterSlaveController(GEOMETRY, ControllerConfig(
        kp=0.4714, desaturate=False, position_tolerance=0.0, yaw_tolerance=0.0))
    controller.set_goal(GOAL, START)
    robot = SwervePlant(GEOMETRY, PlantConfig.ideal(), START)
    speeds, steer = [], []
    for _ in range(2400):
        out = controller.update(robot.pose)
        speeds.append(out.drive_speeds)
        steer.append(out.steer_angles)
        robot.command(out.steer_angles, out.drive_speeds)
        robot.step(0.005)
        assert not controller.steering.reversed
    speeds, steer = np.array(speeds), np.array(steer)
    assert np.all(speeds > 0.0)
    assert np.all(np.diff(speeds, axis=0) < 0.0)
    assert np.max(np.abs(np.diff(steer, axis=0))) < 0.01
    # At the start the master (eq. 9-10: u = k_p (0.5, 0.5)) and front_right (eq. 7:
    # k_p (1.5, 1.5)) both point at 45 deg.
    np.testing.assert_allclose(steer[0, [0, 2]], math.pi / 4.0)


def settle_time(times, states, residual=0.01):
    """Return the first time every state is within ``residual`` of the goal (1, 1, 1)."""
    inside = np.max(np.abs(states - 1.0), axis=1) < residual
    assert np.any(inside)
    return times[int(np.argmax(inside))]


def test_runtime_desaturation_keeps_the_straight_path_and_arrives_sooner():
    """
    With k_p = 10 and desaturation (eq. 24 met by scaling u_tilde), x_dot stays along e.

    The state moves on the straight line x = y = theta from (0, 0, 0) to (1, 1, 1), does not
    overshoot, keeps every wheel <= Psi_max, and settles at least four times sooner than
    with the paper's fixed k_p = 0.4714 (docs/design.md §4.1).
    """
    times, states, commands, _ = run_closed_loop(10.0, dt=0.005, duration=4.0,
                                                 desaturate=True)
    assert np.max(commands) <= PSI_MAX * (1.0 + 1e-9)
    assert np.max(commands) == pytest.approx(PSI_MAX, rel=1e-9)
    off_line = states - states.mean(axis=1, keepdims=True)
    assert np.max(np.abs(off_line)) < 1e-3
    assert np.max(states) < 1.0 + 1e-4
    paper_times, paper_states, _, _ = run_closed_loop(0.4714, dt=0.005, duration=11.0)
    assert settle_time(times, states) * 4.0 < settle_time(paper_times, paper_states)


def u_from_eq_9_and_10(kp, x, xd):
    """
    Return the master input derived from eq. 9-10, W = L = 1 m (the eq. 26 erratum).

    Eq. 9: x_dot = -W/2 w sin x3 + L/2 w cos x3 + u1, so with x_dot = k_p e1, w = k_p e3:
    u1 = k_p [e1 + (0.5 sin x3 - 0.5 cos x3) e3]. Eq. 10: y_dot = W/2 w cos + L/2 w sin + u2,
    so u2 = k_p [e2 + (-0.5 sin x3 - 0.5 cos x3) e3] (eq. 27 as printed). u3 = k_p e3.
    """
    e1, e2, e3 = xd[0] - x[0], xd[1] - x[1], xd[2] - x[2]
    s, c = math.sin(x[2]), math.cos(x[2])
    return np.array([kp * (e1 + (0.5 * s - 0.5 * c) * e3),
                     kp * (e2 + (-0.5 * s - 0.5 * c) * e3),
                     kp * e3])


def u1_as_printed_in_eq_26(kp, x, xd):
    """Eq. 26 as printed: u1 = k_p [(x_d1 - x1) + (0.5 sin x3 + 0.5 cos x3)(x_d3 - x3)]."""
    return kp * ((xd[0] - x[0]) + (0.5 * math.sin(x[2]) + 0.5 * math.cos(x[2]))
                 * (xd[2] - x[2]))


def library_u(kp, pose, goal):
    """Return the controller's u (eq. 21) for the paper's robot, without desaturation."""
    controller = MasterSlaveController(GEOMETRY, ControllerConfig(kp=kp, desaturate=False))
    controller.set_goal(goal, pose)
    return controller.update(pose).u


@settings(max_examples=60, deadline=None)
@given(poses(extent=3.0), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0),
       st.floats(-3.0, 3.0), st.floats(0.05, 2.0))
def test_master_input_follows_eq_9_not_the_printed_eq_26(pose, dx, dy, dtheta, kp):
    """The library's u equals the derivation from eq. 9-10 for any pose and error."""
    goal = Pose2D(pose.x + dx, pose.y + dy, pose.theta + dtheta)
    if math.hypot(dx, dy) < 0.01 and abs(dtheta) < 0.01:
        return
    x, xd = pose.as_array(), np.array([goal.x, goal.y, pose.theta + dtheta])
    np.testing.assert_allclose(library_u(kp, pose, goal), u_from_eq_9_and_10(kp, x, xd),
                               atol=1e-9)


@pytest.mark.parametrize('theta', [0.0, 0.7, -2.0])
def test_printed_eq_26_differs_from_the_library(theta):
    """Where cos x3 != 0 and x_d3 != x3 the printed eq. 26 is off by k_p cos(x3) e3."""
    kp = 0.4714
    pose, goal = Pose2D(0.2, -0.1, theta), Pose2D(1.0, 1.0, theta + 1.0)
    x, xd = pose.as_array(), np.array([goal.x, goal.y, goal.theta])
    u1 = library_u(kp, pose, goal)[0]
    printed = u1_as_printed_in_eq_26(kp, x, xd)
    assert abs(u1 - printed) == pytest.approx(kp * abs(math.cos(theta)) * 1.0, rel=1e-9)
    assert abs(u1 - printed) > 0.1
    assert u1 == pytest.approx(u_from_eq_9_and_10(kp, x, xd)[0], abs=1e-12)


def test_paper_start_command_by_hand():
    """At the start, e = (1, 1, 1), theta = 0: u = k_p (0.5, 0.5, 1) by eq. 9-10."""
    kp = 0.4714
    np.testing.assert_allclose(library_u(kp, START, GOAL), [0.5 * kp, 0.5 * kp, kp],
                               atol=1e-12)
