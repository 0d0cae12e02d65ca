"""
The chassis acceleration limiter: one rigid twist, every wheel within its bounds, progress.

Wheel speeds are computed here from the twist by the master-slave chain written out in the
test (G^-1 by hand, the slaves about the master), not by the code under test.
"""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from strategies import angles, geometries, twists

from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.motion.limits import (
    body_twist_from_u_tilde, change_scale, ChassisAccelerationLimiter, u_tilde_from_body_twist,
    wheel_directions)

PROPERTY = settings(max_examples=60, deadline=None)


def module_velocities(geometry, theta, u_tilde):
    """Return (n, 2) module velocities in odom via u = G^-1 u_tilde and the slaves."""
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    quarter = np.array([[0.0, -1.0], [1.0, 0.0]])
    pm = geometry.positions[geometry.master]
    g = -quarter @ rot @ pm                           # eq. 14: (g_x, g_y)
    omega = u_tilde[2]
    master = np.array(u_tilde[:2]) - g * omega        # eq. 21: u = G^-1 u_tilde
    return np.array([master + omega * quarter @ rot @ (p - pm) for p in geometry.positions])


def speeds(geometry, theta, u_tilde):
    """Return |psi_i| = |m_dot_i| / r (eq. 11)."""
    return np.linalg.norm(module_velocities(geometry, theta, u_tilde), axis=1) / \
        geometry.wheel_radius


def assert_rigid(geometry, theta, u_tilde):
    """Every module moves as the rigid body of u_tilde and its drive axis meets the ICR."""
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    velocities = module_velocities(geometry, theta, u_tilde)
    x_dot, y_dot, omega = u_tilde
    scale = max(1.0, float(np.max(np.abs(velocities))))
    for p, v in zip(geometry.positions, velocities):
        arm = rot @ p
        expected = np.array([x_dot - omega * arm[1], y_dot + omega * arm[0]])
        assert np.allclose(v, expected, atol=1e-9 * scale)
        if abs(omega) > 1e-6:
            icr = np.array([-y_dot / omega, x_dot / omega])   # eq. 1, about base_link
            assert abs(np.dot(arm - icr, v)) <= 1e-7 * scale * max(1.0, np.linalg.norm(icr))


def desaturated(geometry, theta, u_tilde):
    """Return u_tilde scaled so that the fastest wheel is at most Psi_max."""
    fastest = max(speeds(geometry, theta, u_tilde))
    scale = 1.0 if fastest <= geometry.max_wheel_speed else geometry.max_wheel_speed / fastest
    return np.asarray(u_tilde, dtype=float) * scale


def random_desires(draw, count):
    """Draw desired u_tilde values, with reversals (preemptions) among them."""
    values = []
    for _ in range(count):
        twist = draw(twists(speed=3.0, turn_rate=4.0))
        if values and draw(st.booleans()):
            twist = -values[-1] * draw(st.floats(0.5, 1.5))   # a goal the other way
        values.append(np.asarray(twist, dtype=float))
    return values


@PROPERTY
@given(geometries(), angles, st.data())
def test_every_command_is_rigid_and_within_both_limits(geometry, theta, data):
    acceleration = data.draw(st.floats(1.0, 200.0))
    limiter = ChassisAccelerationLimiter(geometry, acceleration)
    desires = random_desires(data.draw, data.draw(st.integers(1, 4)))
    previous = np.zeros(geometry.module_count)
    for desired in desires:
        for _ in range(data.draw(st.integers(1, 30))):
            dt = data.draw(st.floats(0.001, 0.05))
            command = limiter.limit(desired, theta, dt)
            assert_rigid(geometry, theta, command)
            now = speeds(geometry, theta, command)
            bound = acceleration * dt
            assert np.all(np.abs(now - previous) <= bound * (1 + 1e-9) + 1e-12)
            assert np.all(now <= geometry.max_wheel_speed * (1 + 1e-9))
            previous = now
            theta = theta + command[2] * dt   # the heading moves on between commands


@PROPERTY
@given(geometries(), angles, twists(speed=3.0, turn_rate=4.0), twists(speed=3.0, turn_rate=4.0),
       st.floats(0.002, 0.05))
def test_reaches_the_desaturated_target_within_the_step_bound(geometry, theta, start, target,
                                                              dt):
    """
    At a fixed heading it arrives within ceil(M / beta) + 1 steps.

    M = max_i |B_i (target - start)| is the largest change of a wheel's ground velocity;
    every step short of the target moves some wheel by beta = a r dt, so at least that much.
    """
    acceleration = 20.0
    limiter = ChassisAccelerationLimiter(geometry, acceleration)
    start = desaturated(geometry, theta, start)
    limiter.reset(start, theta)
    goal = desaturated(geometry, theta, target)
    change = module_velocities(geometry, theta, goal - start)
    most = float(np.max(np.linalg.norm(change, axis=1)))
    beta = acceleration * geometry.wheel_radius * dt
    steps = math.ceil(most / beta) + 1
    for _ in range(steps):
        command = limiter.limit(target, theta, dt)
    assert np.allclose(command, goal, atol=1e-9 * max(1.0, np.max(np.abs(goal))))


def test_a_reversal_slows_to_rest_before_it_speeds_up_the_other_way():
    """
    +1 m/s to -1 m/s in x: the speed falls by a*r*dt = 0.02 m/s per step, then rises.

    Pure translation: every wheel at |x_dot|/r. Only magnitudes are bounded, so the one
    step that crosses zero may land at up to a*r*dt on the other side.
    """
    geometry = SwerveGeometry.paper_robot()
    limiter = ChassisAccelerationLimiter(geometry, 20.0)
    limiter.reset((1.0, 0.0, 0.0), 0.0)
    history = np.array([limiter.limit((-1.0, 0.0, 0.0), 0.0, 0.01)[0] for _ in range(102)])
    assert np.allclose(history[:49], 1.0 - 0.02 * np.arange(1, 50), atol=1e-12)
    assert np.count_nonzero(np.diff(np.sign(history))) == 1
    magnitudes = np.abs(np.concatenate(([1.0], history)))
    assert np.all(np.abs(np.diff(magnitudes)) <= 0.02 + 1e-12)
    assert history[-1] == pytest.approx(-1.0)
    # Magnitude 1 down to 0 and up to 1 again, 0.02 per step: not sooner than ~99 steps.
    assert np.argmax(history <= -1.0 + 1e-12) >= 97


def test_a_repeated_stamp_repeats_the_last_command():
    limiter = ChassisAccelerationLimiter(SwerveGeometry.paper_robot(), 20.0)
    first = limiter.limit((0.5, 0.2, 0.3), 0.4, 0.01)
    assert np.array_equal(limiter.limit((-0.5, 0.0, 0.0), 0.4, 0.0), first)


def test_holding_the_body_twist_holds_every_wheel_speed_while_the_robot_turns():
    """The same body twist at a new heading is a rotated u_tilde with the same speeds."""
    geometry = SwerveGeometry.paper_robot()
    limiter = ChassisAccelerationLimiter(geometry, 20.0)
    limiter.reset((0.3, 0.1, 1.0), 0.0)
    before = speeds(geometry, 0.0, (0.3, 0.1, 1.0))
    # Desired = the same body twist seen at theta = 0.5: no change at all.
    desired = u_tilde_from_body_twist(body_twist_from_u_tilde((0.3, 0.1, 1.0), 0.0), 0.5)
    command = limiter.limit(desired, 0.5, 0.01)
    assert np.allclose(speeds(geometry, 0.5, command), before, atol=1e-12)
    # The same u_tilde at the new heading would have changed the wheels by far more.
    assert np.max(np.abs(speeds(geometry, 0.5, (0.3, 0.1, 1.0)) - before)) > 0.2


def test_desaturation_scales_uniformly_to_psi_max():
    geometry = SwerveGeometry.paper_robot()
    limiter = ChassisAccelerationLimiter(geometry, 20.0)
    command, k = limiter.desaturate((3.0, -1.0, 2.0), 0.7)
    assert max(speeds(geometry, 0.7, command)) == pytest.approx(geometry.max_wheel_speed)
    assert np.allclose(command, k * np.array([3.0, -1.0, 2.0]))


def test_change_scale_stops_where_a_wheel_first_leaves_its_band():
    # |2 + s*(-4)|: speed 2 falls to 1.5 at s = 0.125 (band 0.5).
    assert change_scale([2.0 + 0j], [-4.0 + 0j], 0.5) == pytest.approx(0.125)
    # Turning at constant speed: the chord dips to |c| cos(angle/2), here by 1 - 0.6 = 0.4.
    # Turning 90 degrees at speed 1: the chord from 1 to i dips to sqrt(0.5) = 0.707.
    assert change_scale([1.0 + 0j], [-1.0 + 1j], 0.3) == 1.0
    # With a band of 0.1 it stops where |1 + s(-1 + i)| = 0.9: 2s^2 - 2s + 1 = 0.81.
    assert change_scale([1.0 + 0j], [-1.0 + 1j], 0.1) == pytest.approx(
        (2.0 - math.sqrt(4.0 - 8.0 * 0.19)) / 4.0, rel=1e-12)


def test_bad_inputs_are_rejected():
    geometry = SwerveGeometry.paper_robot()
    with pytest.raises(ValueError, match='max_wheel_acceleration'):
        ChassisAccelerationLimiter(geometry, 0.0)
    limiter = ChassisAccelerationLimiter(geometry, 20.0)
    with pytest.raises(ValueError, match='finite'):
        limiter.limit((math.nan, 0.0, 0.0), 0.0, 0.01)


def test_wheel_directions_point_along_each_module_velocity():
    """Paper robot turning in place: every wheel tangent to its circle about base_link."""
    geometry = SwerveGeometry.paper_robot()
    angles = wheel_directions(geometry, 0.3, (0.0, 0.0, 1.0))
    for (a, b), angle in zip(geometry.positions, angles):
        # omega J p in base_link: (-b, a), angle atan2(a, -b).
        assert angle == pytest.approx(math.atan2(a, -b))
    pivot = SwerveGeometry.from_lists(['a', 'b'], [0.0, 1.0], [0.0, 0.0], 0.1, 10.0)
    assert math.isnan(wheel_directions(pivot, 0.0, (0.0, 0.0, 1.0))[0])
