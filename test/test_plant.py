"""Tests of the plant model: actuator lags and limits, scrub, noise (docs/design.md §5.6)."""

import math

from kinematics_helpers import slave_velocities, wheel_speeds_and_angles
import numpy as np
import pytest

from swerve_icr_ros.core.kinematics import master_input_from_twist, SwerveGeometry
from swerve_icr_ros.core.plant import PlantConfig, SwervePlant
from swerve_icr_ros.core.se2 import wrap_angle

GEOMETRY = SwerveGeometry.paper_robot()


def plant(**config):
    """Return a plant of the paper's robot with ``config`` overrides of PlantConfig."""
    return SwervePlant(GEOMETRY, PlantConfig(**config))


def test_steer_rate_limit_is_respected():
    """A 2 rad step with a 6 rad/s limit moves at most 6*dt per step and takes >= 1/3 s."""
    robot = plant(steer_time_constant=0.01, max_steer_rate=6.0, drive_time_constant=0.0)
    robot.command([2.0] * 4, [0.0] * 4)
    dt = 0.005
    previous = robot.steer_angles.copy()
    reached_at = None
    for k in range(200):
        robot.step(dt)
        assert np.all(np.abs(robot.steer_angles - previous) <= 6.0 * dt + 1e-12)
        assert np.all(np.abs(robot.steer_rates) <= 6.0 + 1e-9)
        previous = robot.steer_angles.copy()
        if reached_at is None and np.all(np.abs(robot.steer_angles - 2.0) < 1e-3):
            reached_at = (k + 1) * dt
    assert reached_at is not None and reached_at >= 2.0 / 6.0
    assert np.max(np.abs(robot.steer_rates)) < 1.0  # settled


def test_steer_turns_the_shortest_way_round():
    """From 3.0 rad to -3.0 rad the wheel crosses pi (0.28 rad), never passing through 0."""
    robot = plant(steer_time_constant=0.05, max_steer_rate=6.0, drive_time_constant=0.0)
    robot.command([3.0] * 4, [0.0] * 4)
    for _ in range(500):
        robot.step(0.01)
    robot.command([-3.0] * 4, [0.0] * 4)
    for _ in range(100):
        robot.step(0.01)
        assert np.all(np.abs(robot.steer_angles) > 2.99)
    np.testing.assert_allclose(robot.steer_angles, -3.0, atol=1e-6)


def test_first_order_lag_reaches_63_percent_at_tau():
    """A first-order lag covers 1 - 1/e = 63.2 % of a step after one time constant."""
    robot = plant(steer_time_constant=0.2, max_steer_rate=0.0, drive_time_constant=0.1)
    robot.command([1.0] * 4, [5.0] * 4)
    dt = 0.001
    for _ in range(100):
        robot.step(dt)
    np.testing.assert_allclose(robot.drive_speeds, 5.0 * (1.0 - math.exp(-1.0)), rtol=1e-9)
    np.testing.assert_allclose(robot.drive_speeds / 5.0, 0.632, atol=5e-4)
    for _ in range(100):
        robot.step(dt)
    np.testing.assert_allclose(robot.steer_angles, 1.0 - math.exp(-1.0), rtol=1e-9)


def test_wheel_angle_is_the_integral_of_the_lagged_speed():
    """Drive position = integral of 5(1 - e^(-t/tau)) = 5(t - tau(1 - e^(-t/tau)))."""
    robot = plant(drive_time_constant=0.1)
    robot.command([0.0] * 4, [5.0] * 4)
    for _ in range(37):
        robot.step(0.01)
    t = 0.37
    np.testing.assert_allclose(robot.drive_positions,
                               5.0 * (t - 0.1 * (1.0 - math.exp(-t / 0.1))), rtol=1e-9)


def test_chassis_moves_by_what_the_wheels_rolled_while_the_drive_lags():
    """
    No slip: a straight run moves the chassis r * (wheel angle), also during the lag.

    With tau = 0.1 s and 20 ms steps, moving by the end-of-step speed held over each step
    would run 5 * 0.1 * 0.02 * 0.1 / 2 ~ 5 mm ahead of the wheels within a lag.
    """
    robot = plant(drive_time_constant=0.1)
    robot.command([0.0] * 4, [5.0] * 4)
    for _ in range(25):
        robot.step(0.02)
        rolled = 0.1 * robot.drive_positions
        np.testing.assert_allclose(rolled, rolled[0])
        assert robot.pose.x == pytest.approx(rolled[0], abs=1e-12)
    assert robot.pose.y == pytest.approx(0.0, abs=1e-15)
    assert robot.pose.theta == pytest.approx(0.0, abs=1e-15)


def test_drive_saturates_at_psi_max_both_ways():
    """A command beyond Psi_max = 10 rad/s gives exactly +-10 rad/s."""
    robot = plant(drive_time_constant=0.0)
    robot.command([0.0] * 4, [50.0, -50.0, 9.0, -math.inf])
    robot.step(0.01)
    np.testing.assert_allclose(robot.drive_speeds, [10.0, -10.0, 9.0, 0.0])
    lagged = plant(drive_time_constant=0.05)
    lagged.command([0.0] * 4, [1e3] * 4)
    for _ in range(500):
        lagged.step(0.01)
        assert np.all(lagged.drive_speeds <= 10.0)
    np.testing.assert_allclose(lagged.drive_speeds, 10.0)


def test_nan_steer_holds_and_nan_drive_stops():
    """A NaN steer keeps the current angle; a NaN drive counts as zero (safe)."""
    robot = plant(steer_time_constant=0.0, max_steer_rate=0.0, drive_time_constant=0.0)
    robot.command([0.5, 0.5, 0.5, 0.5], [3.0] * 4)
    robot.step(0.01)
    robot.command([math.nan, 1.0, math.nan, math.nan], [math.nan, 3.0, 3.0, math.nan])
    robot.step(0.01)
    np.testing.assert_allclose(robot.steer_angles, [0.5, 1.0, 0.5, 0.5])
    np.testing.assert_allclose(robot.drive_speeds, [0.0, 3.0, 3.0, 0.0])
    assert robot.pose.is_finite()
    assert np.all(np.isfinite(robot.drive_positions))


def test_noise_is_repeatable_with_a_seed_and_differs_between_seeds():
    """Same seed, same readings; another seed, other readings; no noise, true values."""
    def readings(seed, std=0.01):
        robot = plant(steer_noise_std=std, drive_noise_std=std, seed=seed)
        robot.command([0.3] * 4, [4.0] * 4)
        out = []
        for _ in range(20):
            robot.step(0.01)
            out.append(np.concatenate(robot.encoder_readings()))
        return np.array(out), robot
    first, _ = readings(7)
    again, _ = readings(7)
    other, _ = readings(8)
    np.testing.assert_array_equal(first, again)
    assert np.max(np.abs(first - other)) > 1e-4
    clean, robot = readings(7, std=0.0)
    steer, _, wheel_angle, wheel_rate = robot.encoder_readings()
    np.testing.assert_array_equal(steer, robot.steer_angles)
    np.testing.assert_array_equal(wheel_angle, robot.drive_positions)
    np.testing.assert_array_equal(wheel_rate, robot.drive_speeds)
    assert 0.001 < np.std(first[:, :4] - clean[:, :4]) < 0.1


def test_scrub_is_zero_for_rigid_commands_and_positive_for_fighting_wheels():
    """Wheel commands of one rigid motion give no scrub; a wheel turned across gives some."""
    theta = 0.0
    twist = (0.4, 0.1, 0.3)
    u = master_input_from_twist(GEOMETRY.positions[GEOMETRY.master], theta, twist)
    speeds, angles = wheel_speeds_and_angles(
        slave_velocities(GEOMETRY.positions, GEOMETRY.master, theta, u), theta, 0.1)
    robot = plant(steer_time_constant=0.0, max_steer_rate=0.0, drive_time_constant=0.0)
    robot.command(angles, speeds)
    robot.step(0.01)
    assert robot.scrub == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(robot.body_twist, twist, atol=1e-12)
    robot.command(wrap_angle(angles + np.array([0.0, math.pi / 2.0, 0.0, 0.0])), speeds)
    robot.step(0.01)
    assert robot.scrub > 0.05


def test_ideal_plant_moves_exactly_like_the_commanded_twist():
    """PlantConfig.ideal(): commands are reached at once; the pose follows the exact arc."""
    assert PlantConfig.ideal().drive_time_constant == 0.0
    assert PlantConfig.ideal().max_steer_rate == 0.0
    robot = SwervePlant(GEOMETRY, PlantConfig.ideal())
    # A pure rotation at 0.5 rad/s: every wheel tangent to the circle about the centre.
    velocities = slave_velocities(GEOMETRY.positions, GEOMETRY.master, 0.0,
                                  master_input_from_twist(GEOMETRY.positions[0], 0.0,
                                                          (0.0, 0.0, 0.5)))
    speeds, angles = wheel_speeds_and_angles(velocities, 0.0, 0.1)
    np.testing.assert_allclose(speeds, 0.5 * math.sqrt(0.5) / 0.1)
    robot.command(angles, speeds)
    robot.step(2.0)
    assert (robot.pose.x, robot.pose.y) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert robot.pose.theta == pytest.approx(1.0)
    assert robot.time == pytest.approx(2.0)


def test_bad_config_and_step_are_rejected():
    """Negative constants and dt <= 0 raise ValueError."""
    with pytest.raises(ValueError):
        PlantConfig(steer_time_constant=-0.1)
    with pytest.raises(ValueError):
        PlantConfig(max_steer_rate=math.nan)
    with pytest.raises(ValueError):
        plant().step(0.0)
