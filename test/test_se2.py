"""Tests of the SE(2) helpers: angle wrap, exact twist integration, quaternion and yaw."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from swerve_icr_ros.core.se2 import (
    integrate_body_twist, J, Pose2D, quaternion_from_yaw, rotation, wrap_angle,
    yaw_from_quaternion)


def circle_pose(start, vx, vy, omega, t):
    """
    Return the pose after a constant body twist for t seconds, from the circle it draws.

    The body turns about the ICR c = p0 + R(theta0) @ (-vy/omega, vx/omega) (eq. 1 in the
    body frame); after t the position is c + R(omega*t) @ (p0 - c).
    """
    c, s = math.cos(start.theta), math.sin(start.theta)
    lx, ly = -vy / omega, vx / omega
    cx, cy = start.x + c * lx - s * ly, start.y + s * lx + c * ly
    a = omega * t
    dx, dy = start.x - cx, start.y - cy
    return (cx + math.cos(a) * dx - math.sin(a) * dy,
            cy + math.sin(a) * dx + math.cos(a) * dy,
            start.theta + a), (cx, cy)


@pytest.mark.parametrize('dt', [0.001, 0.02, 0.5, 2.0])
def test_constant_twist_stays_on_its_circle_for_any_step(dt):
    """A constant twist integrates exactly: every pose lies on the ICR circle, any dt."""
    start = Pose2D(1.0, -2.0, 0.7)
    vx, vy, omega = 0.8, -0.3, 0.6
    radius = math.hypot(vx, vy) / abs(omega)
    steps = int(round(20.0 / dt)) if dt < 0.5 else 40
    pose = start
    _, centre = circle_pose(start, vx, vy, omega, 0.0)
    for _ in range(steps):
        pose = integrate_body_twist(pose, vx, vy, omega, dt)
        assert math.hypot(pose.x - centre[0], pose.y - centre[1]) == pytest.approx(
            radius, abs=1e-9)
    (x, y, theta), _ = circle_pose(start, vx, vy, omega, steps * dt)
    assert pose.x == pytest.approx(x, abs=1e-9)
    assert pose.y == pytest.approx(y, abs=1e-9)
    assert wrap_angle(pose.theta - theta) == pytest.approx(0.0, abs=1e-9)


def test_one_big_step_equals_many_small_steps():
    """The SE(2) exponential composes: one step of 10 s equals 10000 steps of 1 ms."""
    start = Pose2D(0.0, 0.0, -2.0)
    twist = (0.5, 0.2, -1.3)
    big = integrate_body_twist(start, *twist, 10.0)
    small = start
    for _ in range(10000):
        small = integrate_body_twist(small, *twist, 0.001)
    assert (big.x, big.y) == pytest.approx((small.x, small.y), abs=1e-9)
    assert wrap_angle(big.theta - small.theta) == pytest.approx(0.0, abs=1e-9)


def test_pure_rotation_turns_in_place():
    """A twist (0, 0, omega) turns the robot about its own origin: the position stays."""
    pose = Pose2D(3.0, 4.0, 0.0)
    for _ in range(100):
        pose = integrate_body_twist(pose, 0.0, 0.0, 1.0, 0.1)
    assert (pose.x, pose.y) == (3.0, 4.0)
    assert pose.theta == pytest.approx(wrap_angle(10.0), abs=1e-12)


@pytest.mark.parametrize('omega', [0.0, 1e-12, -1e-10])
def test_translation_and_nearly_straight_motion_follow_the_heading(omega):
    """With omega = 0 (or nearly) the body twist moves along R(theta) @ (vx, vy)."""
    start = Pose2D(1.0, 1.0, math.pi / 3.0)
    pose = integrate_body_twist(start, 2.0, -1.0, omega, 3.0)
    c, s = math.cos(start.theta), math.sin(start.theta)
    assert pose.x == pytest.approx(1.0 + 3.0 * (2.0 * c + 1.0 * s), abs=1e-9)
    assert pose.y == pytest.approx(1.0 + 3.0 * (2.0 * s - 1.0 * c), abs=1e-9)
    assert pose.theta == pytest.approx(start.theta, abs=1e-9)


@pytest.mark.parametrize('angle, wrapped', [
    (math.pi, math.pi), (-math.pi, math.pi), (3.0 * math.pi, math.pi),
    (-3.0 * math.pi, math.pi), (0.0, 0.0), (2.0 * math.pi, 0.0),
    (-0.5, -0.5), (7.0, 7.0 - 2.0 * math.pi), (-7.0, -7.0 + 2.0 * math.pi),
    (1.5 * math.pi, -0.5 * math.pi)])
def test_wrap_angle_edge_cases(angle, wrapped):
    """wrap_angle maps onto (-pi, pi]: pi stays pi and -pi becomes pi."""
    assert float(wrap_angle(angle)) == pytest.approx(wrapped, abs=1e-12)


def test_wrap_angle_on_arrays_is_elementwise():
    """An array wraps element by element and keeps its shape."""
    angles = np.array([[-math.pi, math.pi], [1.5 * math.pi, -2.5 * math.pi]])
    wrapped = wrap_angle(angles)
    assert wrapped.shape == (2, 2)
    np.testing.assert_allclose(wrapped, [[math.pi, math.pi], [-0.5 * math.pi, -0.5 * math.pi]],
                               atol=1e-12)


def test_wrap_angle_stays_in_range_next_to_odd_multiples_of_pi():
    """
    Angles a few ulps either side of (2k+1) pi still wrap into (-pi, pi].

    Rounding is where a wrap formula fails: pi + 1 ulp may come out as -pi, 3 pi + 1 ulp
    as a hair above pi.
    """
    neighbours = []
    for k in range(-200, 201):
        value = (2 * k + 1) * math.pi
        for _ in range(4):
            value = np.nextafter(value, -math.inf)
        for _ in range(9):
            neighbours.append(value)
            value = np.nextafter(value, math.inf)
    wrapped = wrap_angle(np.array(neighbours))
    assert np.all(wrapped > -math.pi) and np.all(wrapped <= math.pi)
    assert float(wrap_angle(np.nextafter(math.pi, 4.0))) > -math.pi
    np.testing.assert_allclose(np.cos(wrapped), -1.0, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.floats(-1e3, 1e3, allow_nan=False))
def test_wrap_angle_lands_in_half_open_interval_and_keeps_direction(angle):
    """Any angle wraps into (-pi, pi] and still points the same way."""
    wrapped = float(wrap_angle(angle))
    assert -math.pi < wrapped <= math.pi
    assert math.cos(wrapped) == pytest.approx(math.cos(angle), abs=1e-9)
    assert math.sin(wrapped) == pytest.approx(math.sin(angle), abs=1e-9)


def test_rotation_and_quarter_turn():
    """R(theta) turns (1, 0) to (cos, sin), composes additively; J is R(pi/2)."""
    np.testing.assert_allclose(rotation(0.3) @ [1.0, 0.0], [math.cos(0.3), math.sin(0.3)])
    np.testing.assert_allclose(rotation(0.3) @ rotation(1.1), rotation(1.4), atol=1e-15)
    np.testing.assert_allclose(J, rotation(math.pi / 2.0), atol=1e-15)


def quaternion_rotation_matrix(x, y, z, w):
    """Return the top-left 2x2 block of the rotation matrix of a unit quaternion."""
    return np.array([[1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w)],
                     [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z)]])


@pytest.mark.parametrize('yaw', [0.0, 0.4, -1.2, math.pi / 2.0, 3.0, math.pi, -math.pi])
def test_quaternion_from_yaw_is_the_planar_rotation(yaw):
    """The quaternion of a yaw is unit, about z only, and rotates like R(yaw)."""
    q = quaternion_from_yaw(yaw)
    assert q[0] == 0.0 and q[1] == 0.0
    assert math.fsum(v * v for v in q) == pytest.approx(1.0)
    np.testing.assert_allclose(quaternion_rotation_matrix(*q), rotation(yaw), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(st.floats(-10.0, 10.0, allow_nan=False))
def test_yaw_round_trips_through_the_quaternion(yaw):
    """Round trip yaw -> quaternion -> yaw gives the wrapped yaw; q and -q agree."""
    q = quaternion_from_yaw(yaw)
    assert wrap_angle(yaw_from_quaternion(*q) - yaw) == pytest.approx(0.0, abs=1e-9)
    assert wrap_angle(yaw_from_quaternion(*(-v for v in q)) - yaw) == pytest.approx(
        0.0, abs=1e-9)
    assert -math.pi < yaw_from_quaternion(*q) <= math.pi


def test_yaw_of_pi_is_pi_not_minus_pi():
    """A half turn reads as +pi, the end of (-pi, pi] that wrap_angle keeps."""
    assert yaw_from_quaternion(*quaternion_from_yaw(-math.pi)) == pytest.approx(math.pi)
    assert yaw_from_quaternion(0.0, 0.0, 1.0, 0.0) == pytest.approx(math.pi)


@pytest.mark.parametrize('scale', [1.0, 2.0, 0.3, 1e-3])
def test_yaw_of_a_non_unit_quaternion_is_that_of_the_normalized_one(scale):
    """
    A quaternion typed by hand, e.g. (0, 0, 1, 1), means 90 deg; its norm must not matter.

    ``ros2 topic pub`` goal poses carry what the user typed (w defaults to 1).
    """
    assert yaw_from_quaternion(0.0, 0.0, scale, scale) == pytest.approx(math.pi / 2.0)
    q = np.array(quaternion_from_yaw(-2.4)) * scale
    assert yaw_from_quaternion(*q) == pytest.approx(-2.4)
    assert yaw_from_quaternion(0.0, 0.0, 0.0, 0.0) == 0.0


def test_yaw_ignores_roll_after_yaw():
    """The yaw of q_z(yaw) * q_x(roll) (ZYX order) is yaw: a tilt does not change it."""
    yaw, roll = 1.1, 0.3
    zw, zz = math.cos(yaw / 2.0), math.sin(yaw / 2.0)
    xw, xx = math.cos(roll / 2.0), math.sin(roll / 2.0)
    # Hamilton product (0, 0, zz, zw) * (xx, 0, 0, xw), as (x, y, z, w).
    q = (zw * xx, zz * xx, zz * xw, zw * xw)
    assert yaw_from_quaternion(*q) == pytest.approx(yaw, abs=1e-12)


def test_pose_is_finite():
    """Pose2D.is_finite rejects NaN and infinity in any component."""
    assert Pose2D(1.0, 2.0, 3.0).is_finite()
    assert not Pose2D(math.nan, 0.0, 0.0).is_finite()
    assert not Pose2D(0.0, math.inf, 0.0).is_finite()
    assert not Pose2D(0.0, 0.0, -math.inf).is_finite()
    np.testing.assert_array_equal(Pose2D(1.0, 2.0, 3.0).as_array(), [1.0, 2.0, 3.0])
