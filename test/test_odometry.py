"""Tests of wheel odometry: it must reproduce the plant's true pose from its encoders."""

import math

import numpy as np
import pytest

from swerve_icr_ros.core.controller import ControllerConfig, MasterSlaveController
from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.odometry import WheelOdometry
from swerve_icr_ros.core.plant import PlantConfig, SwervePlant
from swerve_icr_ros.core.se2 import Pose2D, wrap_angle
from swerve_icr_ros.drive.interface import ModuleTarget
from swerve_icr_ros.drive.sim_io import SimDriveIO

GEOMETRY = SwerveGeometry.paper_robot()
START = Pose2D(0.5, -1.0, 0.3)


def follow(plant, odometry, steps, dt, command):
    """
    Step the plant with ``command(plant)`` each cycle, feeding odometry its encoders.

    Returns the largest position and heading difference between odometry and the truth.
    """
    steer, _, wheel_angle, wheel_rate = plant.encoder_readings()
    odometry.update(steer, wheel_angle, wheel_rate)
    worst_position = worst_heading = 0.0
    for _ in range(steps):
        plant.command(*command(plant))
        plant.step(dt)
        steer, _, wheel_angle, wheel_rate = plant.encoder_readings()
        pose = odometry.update(steer, wheel_angle, wheel_rate)
        worst_position = max(worst_position, math.hypot(pose.x - plant.pose.x,
                                                        pose.y - plant.pose.y))
        worst_heading = max(worst_heading, abs(float(wrap_angle(pose.theta - plant.pose.theta))))
    return worst_position, worst_heading


def constant(angles, speeds):
    """Return a command function that always asks for the same steer angles and speeds."""
    return lambda plant: (angles, speeds)


def rotation_command(rate):
    """
    Wheel commands that turn the paper's robot in place at ``rate`` rad/s.

    Each module at (a, b) moves perpendicular to its position: angle atan2(a, -b), speed
    rate * |p| / r (sqrt(0.5) m from the centre).
    """
    angles = [math.atan2(a, -b) for a, b in GEOMETRY.positions]
    return constant(angles, [rate * math.sqrt(0.5) / 0.1] * 4)


def test_pure_translation_is_reproduced():
    """All wheels at 0.4 rad, 6 rad/s: a straight line, odometry equal to the truth."""
    plant = SwervePlant(GEOMETRY, PlantConfig.ideal(), START)
    odometry = WheelOdometry(GEOMETRY, START)
    position, heading = follow(plant, odometry, 300, 0.01, constant([0.4] * 4, [6.0] * 4))
    assert position < 1e-9 and heading < 1e-9
    travelled = math.hypot(plant.pose.x - START.x, plant.pose.y - START.y)
    assert travelled == pytest.approx(6.0 * 0.1 * 3.0)
    assert plant.pose.theta == pytest.approx(START.theta)


def test_pure_rotation_is_reproduced():
    """Turning in place at 0.8 rad/s for 5 s: odometry turns 4 rad and stays put."""
    plant = SwervePlant(GEOMETRY, PlantConfig.ideal(), START)
    odometry = WheelOdometry(GEOMETRY, START)
    position, heading = follow(plant, odometry, 500, 0.01, rotation_command(0.8))
    assert position < 1e-9 and heading < 1e-9
    assert (odometry.pose.x, odometry.pose.y) == pytest.approx((START.x, START.y), abs=1e-9)
    assert odometry.pose.theta == pytest.approx(float(wrap_angle(START.theta + 4.0)))
    assert odometry.scrub == pytest.approx(0.0, abs=1e-12)


def closed_loop_command(goal):
    """Return a command function that drives to ``goal`` with the controller (k_p = 0.4714)."""
    controller = MasterSlaveController(GEOMETRY, ControllerConfig(kp=0.4714))
    controller.set_goal(goal, START)

    def command(plant):
        out = controller.update(plant.pose, plant.steer_angles)
        return out.steer_angles, out.drive_speeds
    return command


def test_combined_motion_is_reproduced_exactly_with_ideal_actuators():
    """The controller's drive to a goal (translate and turn at once) integrates exactly."""
    plant = SwervePlant(GEOMETRY, PlantConfig.ideal(), START)
    odometry = WheelOdometry(GEOMETRY, START)
    goal = Pose2D(1.5, 0.5, -1.0)
    position, heading = follow(plant, odometry, 800, 0.01, closed_loop_command(goal))
    assert position < 1e-9 and heading < 1e-9
    assert math.hypot(plant.pose.x - goal.x, plant.pose.y - goal.y) < 0.05


def test_combined_motion_is_reproduced_with_lagging_actuators():
    """
    With steer and drive lags at the sim's 100 Hz, odometry still matches the truth.

    The plant moves the chassis by what the wheels rolled over each step, at the step's
    final steer angles, which is what the encoders tell the odometry.
    """
    plant = SwervePlant(GEOMETRY, PlantConfig(), START)
    odometry = WheelOdometry(GEOMETRY, START)
    position, heading = follow(plant, odometry, 800, 0.01,
                               closed_loop_command(Pose2D(1.5, 0.5, -1.0)))
    assert position < 1e-9 and heading < 1e-9
    assert math.hypot(plant.pose.x - 1.5, plant.pose.y - 0.5) < 0.05


def test_odometry_through_the_sim_drive_io():
    """The same through SimDriveIO: targets in, measurements out, one per module."""
    plant = SwervePlant(GEOMETRY, PlantConfig.ideal(), START)
    io = SimDriveIO(plant, 0.01)   # each write, then read, steps the plant by 0.01 s
    odometry = WheelOdometry(GEOMETRY, START)
    targets = [ModuleTarget(0.0, 5.0)] * 4
    for _ in range(101):
        readings = io.read().modules
        assert len(readings) == 4 and all(math.isnan(r.drive_current) for r in readings)
        odometry.update([r.steer_angle for r in readings],
                        [r.drive_position for r in readings],
                        [r.drive_velocity for r in readings])
        io.write(targets)
    # 100 integrated steps of 0.5 m/s along the heading.
    assert odometry.pose.x == pytest.approx(START.x + 0.5 * math.cos(START.theta))
    assert odometry.pose.y == pytest.approx(START.y + 0.5 * math.sin(START.theta))
    np.testing.assert_allclose(odometry.body_twist, [0.5, 0.0, 0.0], atol=1e-12)
    io.stop()
    io.read()
    np.testing.assert_allclose(plant.drive_speeds, 0.0)
    with pytest.raises(ValueError):
        io.write(targets[:3])


def test_reset_restarts_integration_from_the_new_pose():
    """After reset the next update only takes the wheel angles; it does not jump."""
    odometry = WheelOdometry(GEOMETRY)
    odometry.update([0.0] * 4, [0.0] * 4, [0.0] * 4)
    odometry.update([0.0] * 4, [10.0] * 4, [0.0] * 4)
    assert odometry.pose.x == pytest.approx(1.0)
    odometry.reset(Pose2D(5.0, 5.0, 0.0))
    assert odometry.update([0.0] * 4, [20.0] * 4, [0.0] * 4) == Pose2D(5.0, 5.0, 0.0)
    odometry.update([0.0] * 4, [21.0] * 4, [0.0] * 4)
    assert odometry.pose.x == pytest.approx(5.1)
