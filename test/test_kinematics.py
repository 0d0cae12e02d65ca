"""Tests of the master-slave kinematics (the paper's eq. 1, 3-14, 20-21) and steer flips."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
from kinematics_helpers import (rigid_body_module_velocities, slave_velocities,
                                wheel_speeds_and_angles)
import numpy as np
import pytest
from strategies import angles, geometries, poses, twists

from swerve_icr_ros.core.kinematics import (
    ForwardKinematics, g_inverse, g_matrix, instantaneous_center_of_rotation,
    master_input_from_twist, SteerAngleOptimizer, SwerveGeometry)
from swerve_icr_ros.core.se2 import wrap_angle

PROPERTY = settings(max_examples=60, deadline=None)


def module_velocity(x_dot, y_dot, omega, theta, a, b):
    """
    Velocity in odom of a module at (a, b) in base_link, eq. 5-8 generalized.

    Eq. 5-8 are m_dot = (x_dot - omega(a sin theta + b cos theta),
    y_dot + omega(a cos theta - b sin theta)) for the corners (+-W/2, +-L/2).
    """
    s, c = math.sin(theta), math.cos(theta)
    return np.array([x_dot - omega * (a * s + b * c), y_dot + omega * (a * c - b * s)])


def icr_eq1(x, y, twist):
    """Return the ICR of eq. 1: (x - y_dot/omega, y + x_dot/omega)."""
    return np.array([x - twist[1] / twist[2], y + twist[0] / twist[2]])


@PROPERTY
@given(geometries(), angles)
def test_g_inverse_inverts_g_and_det_g_is_one(geometry, theta):
    """G^-1 G = I and det G = 1 for every master and heading (eq. 14, 20-21)."""
    p_m = geometry.positions[geometry.master]
    g = g_matrix(p_m, theta)
    np.testing.assert_allclose(g_inverse(p_m, theta) @ g, np.eye(3), atol=1e-12)
    assert np.linalg.det(g) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize('theta', [0.0, 0.4, math.pi / 2.0, -2.5])
def test_g_third_column_is_eq_14_for_the_paper_master(theta):
    """For m1 = (-W/2, L/2): g_3 = (-W/2 sin + L/2 cos, W/2 cos + L/2 sin, 1) (eq. 14)."""
    half = 0.5
    s, c = math.sin(theta), math.cos(theta)
    g = g_matrix(np.array([-half, half]), theta)
    np.testing.assert_allclose(g[:, 2], [-half * s + half * c, half * c + half * s, 1.0],
                               atol=1e-15)
    np.testing.assert_array_equal(g[:, :2], [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])


@PROPERTY
@given(geometries(), poses(), twists(min_turn_rate=0.05))
def test_slaves_are_rigid_and_their_drive_axes_meet_at_the_icr(geometry, pose, twist):
    """
    Slave velocities equal r_dot + omega J R p_i, and each drive axis passes the ICR.

    The master input u = G^-1 x_dot (eq. 21); the slaves follow (eq. 5-8). A wheel's drive
    axis is the line through the module perpendicular to its velocity; it passes through
    the ICR of eq. 1 exactly when (m_i - ICR) . m_dot_i = 0.
    """
    u = master_input_from_twist(geometry.positions[geometry.master], pose.theta, twist)
    velocities = slave_velocities(geometry.positions, geometry.master, pose.theta, u)
    icr = icr_eq1(pose.x, pose.y, twist)
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    for (a, b), velocity in zip(geometry.positions, velocities):
        expected = module_velocity(*twist, pose.theta, a, b)
        np.testing.assert_allclose(velocity, expected, atol=1e-9)
        module = np.array([pose.x + c * a - s * b, pose.y + s * a + c * b])
        lever = module - icr
        assert abs(np.dot(lever, velocity)) <= 1e-9 * (1.0 + np.linalg.norm(lever))
    np.testing.assert_allclose(
        rigid_body_module_velocities(geometry.positions, pose.theta, twist), velocities,
        atol=1e-9)
    assert instantaneous_center_of_rotation(pose.x, pose.y, twist) == pytest.approx(
        tuple(icr), abs=1e-9)


@PROPERTY
@given(geometries(), angles, twists())
def test_master_input_reproduces_the_twist_through_g(geometry, theta, twist):
    """x_dot = G u with u = G^-1 x_dot, and u's first two entries are the master's velocity."""
    p_m = geometry.positions[geometry.master]
    u = master_input_from_twist(p_m, theta, twist)
    np.testing.assert_allclose(g_matrix(p_m, theta) @ u, twist, atol=1e-12)
    np.testing.assert_allclose(u[:2], module_velocity(*twist, theta, *p_m), atol=1e-12)
    assert u[2] == twist[2]


@PROPERTY
@given(geometries(), angles, twists(), st.booleans())
def test_forward_of_inverse_kinematics_is_the_twist_with_zero_scrub(geometry, theta, twist,
                                                                    optimize):
    """
    Wheel commands from a twist (eq. 11-12), read back by forward kinematics, give it.

    With ``optimize`` the commands first pass the steer flip; the ground velocity and hence
    the twist must not change.
    """
    u = master_input_from_twist(geometry.positions[geometry.master], theta, twist)
    velocities = slave_velocities(geometry.positions, geometry.master, theta, u)
    speeds, steer = wheel_speeds_and_angles(velocities, theta, geometry.wheel_radius)
    if optimize:
        optimizer = SteerAngleOptimizer(geometry.module_count, hold_speed=0.0,
                                        initial_angles=np.full(geometry.module_count, 2.0))
        speeds, steer = optimizer.optimize(speeds, steer)
    body, scrub = ForwardKinematics(geometry).body_twist(speeds, steer)
    c, s = math.cos(theta), math.sin(theta)
    expected = [c * twist[0] + s * twist[1], -s * twist[0] + c * twist[1], twist[2]]
    np.testing.assert_allclose(body, expected, atol=1e-9)
    assert scrub == pytest.approx(0.0, abs=1e-9)


@PROPERTY
@given(geometries(), angles, twists())
def test_wheel_speed_and_angle_are_eq_11_and_12(geometry, theta, twist):
    """psi_i = |m_dot_i| / r and phi_i = atan2(m_dot_iy, m_dot_ix) - theta, wrapped."""
    velocities = rigid_body_module_velocities(geometry.positions, theta, twist)
    speeds, steer = wheel_speeds_and_angles(velocities, theta, geometry.wheel_radius)
    for (vx, vy), psi, phi in zip(velocities, speeds, steer):
        assert psi == pytest.approx(math.hypot(vx, vy) / geometry.wheel_radius, abs=1e-9)
        assert -math.pi < phi <= math.pi
        if math.hypot(vx, vy) > 1e-9:
            assert math.cos(phi + theta) * math.hypot(vx, vy) == pytest.approx(vx, abs=1e-9)
            assert math.sin(phi + theta) * math.hypot(vx, vy) == pytest.approx(vy, abs=1e-9)


# Hand-derived module velocities of the paper's robot (W = L = 1 m) for the twist
# (x_dot, y_dot, omega) = (0.3, -0.2, 0.5), from eq. 5-8 with W/2 = L/2 = 0.5:
# theta = 0 (sin 0, cos 1):
#   m1 = (-0.25 + 0.3, -0.25 - 0.2) = (0.05, -0.45)
#   m2 = (-0.25 + 0.3, 0.25 - 0.2) = (0.05, 0.05)
#   m3 = (0.25 + 0.3, 0.25 - 0.2) = (0.55, 0.05)
#   m4 = (0.25 + 0.3, -0.25 - 0.2) = (0.55, -0.45)
# theta = pi/2 (sin 1, cos 0):
#   m1 = (0.25 + 0.3, -0.25 - 0.2) = (0.55, -0.45)
#   m2 = (-0.25 + 0.3, -0.25 - 0.2) = (0.05, -0.45)
#   m3 = (-0.25 + 0.3, 0.25 - 0.2) = (0.05, 0.05)
#   m4 = (0.25 + 0.3, 0.25 - 0.2) = (0.55, 0.05)
HAND_VELOCITIES = {
    0.0: [(0.05, -0.45), (0.05, 0.05), (0.55, 0.05), (0.55, -0.45)],
    math.pi / 2.0: [(0.55, -0.45), (0.05, -0.45), (0.05, 0.05), (0.55, 0.05)],
}


@pytest.mark.parametrize('theta', sorted(HAND_VELOCITIES))
def test_paper_robot_module_velocities_match_hand_derivation(theta):
    """The library's m_dot_1..4 equal the numbers worked out by hand from eq. 5-8."""
    geometry = SwerveGeometry.paper_robot()
    twist = (0.3, -0.2, 0.5)
    u = master_input_from_twist(geometry.positions[geometry.master], theta, twist)
    velocities = slave_velocities(geometry.positions, geometry.master, theta, u)
    np.testing.assert_allclose(velocities, HAND_VELOCITIES[theta], atol=1e-12)
    np.testing.assert_allclose(u[:2], HAND_VELOCITIES[theta][0], atol=1e-12)
    speeds, steer = wheel_speeds_and_angles(velocities, theta, 0.1)
    # eq. 11 by hand for m1 at theta = 0: sqrt(0.05^2 + 0.45^2) / 0.1 = 4.5277 rad/s.
    if theta == 0.0:
        assert speeds[0] == pytest.approx(4.52769, abs=1e-5)
        assert steer[1] == pytest.approx(math.pi / 4.0)
    else:
        # m3 = (0.05, 0.05) points at 45 deg in odom, i.e. -45 deg from a heading of 90 deg.
        assert steer[2] == pytest.approx(-math.pi / 4.0)


def test_icr_is_none_for_pure_translation():
    """With omega = 0 the ICR is at infinity: the function says None (eq. 1)."""
    assert instantaneous_center_of_rotation(1.0, 2.0, (0.4, 0.1, 0.0)) is None
    assert instantaneous_center_of_rotation(1.0, 2.0, (0.4, 0.1, 0.5)) == pytest.approx(
        (1.0 - 0.2, 2.0 + 0.8))


@PROPERTY
@given(geometries(), st.lists(st.floats(0.0, 30.0), min_size=8, max_size=8),
       st.lists(angles, min_size=8, max_size=8))
def test_flipped_module_command_gives_the_same_ground_velocity(geometry, speeds, steer):
    """(phi + pi, -psi) rolls the wheel over the floor exactly as (phi, psi) does."""
    n = geometry.module_count
    speeds, steer = np.array(speeds[:n]), np.array(steer[:n])
    kinematics = ForwardKinematics(geometry)
    np.testing.assert_allclose(kinematics.wheel_ground_vectors(-speeds, steer + math.pi),
                               kinematics.wheel_ground_vectors(speeds, steer), atol=1e-9)


@PROPERTY
@given(st.integers(2, 8).flatmap(lambda n: st.tuples(
    st.lists(st.lists(angles, min_size=n, max_size=n), min_size=1, max_size=8),
    st.lists(st.lists(st.floats(0.0, 20.0), min_size=n, max_size=n), min_size=8,
             max_size=8))))
def test_robot_wide_flip_never_splits_modules(case):
    """
    Every cycle all moving modules are forward, or all reversed; none split.

    Each output must also reproduce the requested ground velocity (speed along angle), and
    a module below hold_speed keeps its previous angle.
    """
    angle_sets, speed_sets = case
    n = len(angle_sets[0])
    optimizer = SteerAngleOptimizer(n, hysteresis=0.1, hold_speed=0.5)
    for requested, speeds in zip(angle_sets, speed_sets):
        requested, speeds = np.array(requested), np.array(speeds)
        previous = optimizer.last_angles.copy()
        drive, steer = optimizer.optimize(speeds, requested)
        moving = speeds >= 0.5
        same = np.isclose(np.cos(steer - requested), 1.0, atol=1e-9) & (drive >= 0.0)
        flipped = np.isclose(np.cos(steer - requested), -1.0, atol=1e-9) & (drive <= 0.0)
        assert np.all(same[moving]) or np.all(flipped[moving])
        np.testing.assert_allclose(np.abs(drive), speeds)
        np.testing.assert_allclose(steer[~moving], previous[~moving])
        np.testing.assert_allclose((drive * np.cos(steer))[moving],
                                   (speeds * np.cos(requested))[moving], atol=1e-9)
        np.testing.assert_allclose((drive * np.sin(steer))[moving],
                                   (speeds * np.sin(requested))[moving], atol=1e-9)


def test_the_whole_robot_flips_when_most_travel_is_saved():
    """
    One module 170 deg away and three 10 deg away: all flip or none, by the worst travel.

    Forward, the worst travel is 170 deg; reversed it is 170 deg as well (the three others
    would turn 170 deg) so nothing flips. With all four 120 deg away, all four flip.
    """
    optimizer = SteerAngleOptimizer(4, hysteresis=0.1)
    speeds = np.ones(4)
    drive, _ = optimizer.optimize(speeds, np.radians([170.0, 10.0, 10.0, 10.0]))
    assert np.all(drive > 0.0)
    optimizer.reset(np.zeros(4))
    drive, steer = optimizer.optimize(speeds, np.radians([120.0, 120.0, 120.0, 120.0]))
    np.testing.assert_allclose(drive, -1.0)
    np.testing.assert_allclose(steer, np.radians(-60.0))


@pytest.mark.parametrize('start_reversed', [False, True])
def test_flip_hysteresis_prevents_flip_flop_within_the_band(start_reversed):
    """
    Angles oscillating within 90 deg +- hysteresis/2 of the wheels never change the sense.

    The wheels stay at 0 (reset each cycle, as a slow steer would); the command swings
    across 90 deg inside the band. Outside the band the sense does change, once.
    """
    h = 0.2
    optimizer = SteerAngleOptimizer(1, hysteresis=h)
    optimizer.reversed = start_reversed
    base = math.pi / 2.0 if not start_reversed else -math.pi / 2.0
    for k in range(40):
        optimizer.reset([0.0 if not start_reversed else math.pi])
        offset = 0.45 * h * (1.0 if k % 2 else -1.0)
        optimizer.optimize(np.array([1.0]), np.array([base + offset]))
        assert optimizer.reversed is start_reversed
    optimizer.reset([0.0 if not start_reversed else math.pi])
    optimizer.optimize(np.array([1.0]), np.array([base + (0.55 * h if not start_reversed
                                                          else -0.55 * h)]))
    assert optimizer.reversed is not start_reversed


def test_flip_threshold_is_ninety_degrees_plus_half_the_hysteresis():
    """A single module flips only beyond 90 deg + hysteresis/2 of steer travel."""
    h = 0.1
    for travel, flips in ((math.pi / 2.0 + 0.49 * h, False), (math.pi / 2.0 + 0.51 * h, True)):
        optimizer = SteerAngleOptimizer(1, hysteresis=h)
        drive, steer = optimizer.optimize(np.array([2.0]), np.array([travel]))
        assert optimizer.reversed is flips
        assert drive[0] == (-2.0 if flips else 2.0)
        assert steer[0] == pytest.approx(float(wrap_angle(travel + (math.pi if flips else 0.0))))


def test_zero_speed_module_holds_its_angle():
    """A module slower than hold_speed keeps its last angle; the others steer."""
    optimizer = SteerAngleOptimizer(2, hold_speed=0.01, initial_angles=[0.7, 0.7])
    drive, steer = optimizer.optimize(np.array([0.0, 1.0]), np.array([-2.0, 0.2]))
    assert steer[0] == pytest.approx(0.7)
    assert steer[1] == pytest.approx(0.2)
    assert drive[0] == 0.0


def test_geometry_rejects_bad_robots():
    """Fewer than two modules, coincident modules, bad radius or master raise ValueError."""
    good = {'names': ('a', 'b'), 'positions': np.array([[0.0, 0.0], [1.0, 0.0]]),
            'wheel_radius': 0.1, 'max_wheel_speed': 10.0}
    SwerveGeometry(**good)
    for change in ({'names': ('a',), 'positions': np.zeros((1, 2))},
                   {'positions': np.zeros((2, 2))},
                   {'names': ('a', 'a')},
                   {'wheel_radius': 0.0},
                   {'max_wheel_speed': math.nan},
                   {'master': 2}):
        with pytest.raises(ValueError):
            SwerveGeometry(**{**good, **change})
    with pytest.raises(ValueError):
        SwerveGeometry.from_lists(['a', 'b'], [0.0, 1.0], [0.0, 0.0], 0.1, 10.0, 'c')


def test_paper_robot_is_the_contract_default():
    """The paper's robot: master rear_left at (-0.5, 0.5), r = 0.1 m, Psi_max = 10 rad/s."""
    geometry = SwerveGeometry.paper_robot()
    assert geometry.names == ('rear_left', 'front_left', 'front_right', 'rear_right')
    np.testing.assert_array_equal(geometry.positions,
                                  [[-0.5, 0.5], [0.5, 0.5], [0.5, -0.5], [-0.5, -0.5]])
    assert geometry.master == 0
    assert geometry.max_ground_speed == pytest.approx(1.0)
    assert geometry.steer_joint(2) == 'front_right_steer_joint'
    assert geometry.drive_joint(3) == 'rear_right_drive_joint'
