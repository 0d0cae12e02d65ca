"""The master-slave controller: eq. 21-23 and what a real robot needs (docs/design.md §4)."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from strategies import geometries, poses

from swerve_icr_ros.core.controller import (
    ControllerConfig, ControllerState, desaturation_scale, exact_kp_bound,
    MasterSlaveController, pose_error, steer_alignment_scale)
from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.plant import PlantConfig, SwervePlant
from swerve_icr_ros.core.se2 import Pose2D

ORIGIN = Pose2D(0.0, 0.0, 0.0)


def paper_controller(**config):
    """Return a controller for the paper's robot with ``config`` overrides."""
    return MasterSlaveController(SwerveGeometry.paper_robot(), ControllerConfig(**config))


def test_inside_the_tolerances_the_robot_stops_and_holds_its_steer():
    """Inside both tolerances: zero drive, steer angles held, state REACHED."""
    controller = paper_controller(position_tolerance=0.01, yaw_tolerance=0.01)
    controller.set_goal(Pose2D(1.0, 1.0, 0.0), ORIGIN)
    moving = controller.update(ORIGIN)
    assert moving.state is ControllerState.TRACKING
    assert np.all(np.abs(moving.drive_speeds) > 0.0)
    out = controller.update(Pose2D(0.995, 1.004, 0.008))
    assert out.state is ControllerState.REACHED
    np.testing.assert_array_equal(out.drive_speeds, np.zeros(4))
    np.testing.assert_allclose(out.steer_angles, moving.steer_angles)


def test_goal_tolerance_has_a_factor_two_hysteresis():
    """1.5x the tolerance: not reached on the way in, still reached once there; 2.5x leaves."""
    controller = paper_controller(position_tolerance=0.01, yaw_tolerance=0.01)
    controller.set_goal(Pose2D(1.0, 0.0, 0.0), ORIGIN)
    assert controller.update(Pose2D(0.985, 0.0, 0.0)).state is ControllerState.TRACKING
    assert controller.update(Pose2D(0.999, 0.0, 0.0)).state is ControllerState.REACHED
    assert controller.update(Pose2D(0.985, 0.0, 0.0)).state is ControllerState.REACHED
    assert controller.update(Pose2D(1.0, 0.0, 0.015)).state is ControllerState.REACHED
    out = controller.update(Pose2D(1.0, 0.0, 0.025))
    assert out.state is ControllerState.TRACKING
    assert np.any(out.drive_speeds != 0.0)


def test_no_goal_means_idle_zero_drive():
    """Before any goal, and after clear_goal, the controller holds (IDLE, zero drive)."""
    controller = paper_controller()
    out = controller.update(ORIGIN)
    assert out.state is ControllerState.IDLE
    np.testing.assert_array_equal(out.drive_speeds, np.zeros(4))
    controller.set_goal(Pose2D(1.0, 0.0, 0.0), ORIGIN)
    assert controller.update(ORIGIN).state is ControllerState.TRACKING
    controller.clear_goal()
    out = controller.update(ORIGIN)
    assert out.state is ControllerState.IDLE
    np.testing.assert_array_equal(out.drive_speeds, np.zeros(4))


def test_module_at_the_icr_holds_its_last_angle():
    """
    A wheel at the ICR has zero speed (eq. 1, 11): it keeps its previous steer angle.

    First a translation along +45 deg sets every wheel to pi/4. Then from the origin the
    error (-0.05, -0.05, 0.1) turns the robot about (-e_y/e_theta, e_x/e_theta) =
    (0.5, -0.5), which is front_right: its speed is zero and its angle must stay pi/4,
    while its neighbours front_left and rear_right steer to 0 and pi/2.
    """
    controller = paper_controller(kp=0.2)
    controller.set_goal(Pose2D(1.0, 1.0, 0.0), ORIGIN)
    np.testing.assert_allclose(controller.update(ORIGIN).steer_angles, math.pi / 4.0)
    controller.set_goal(Pose2D(-0.05, -0.05, 0.1), ORIGIN)
    out = controller.update(ORIGIN)
    assert out.icr == pytest.approx((0.5, -0.5))
    assert abs(out.drive_speeds[2]) < 1e-9
    assert out.steer_angles[2] == pytest.approx(math.pi / 4.0)
    assert np.all(np.abs(np.sin(out.steer_angles[[1, 3]] - math.pi / 4.0)) > 0.7)


def test_heading_error_is_wrapped_the_short_way():
    """A goal at +179 deg from -179 deg is a 2 deg turn clockwise, not 358 deg (eq. 23)."""
    pose = Pose2D(0.0, 0.0, math.radians(-179.0))
    goal = Pose2D(0.0, 0.0, math.radians(179.0))
    np.testing.assert_allclose(pose_error(goal, pose), [0.0, 0.0, math.radians(-2.0)])
    controller = paper_controller(kp=0.5)
    controller.set_goal(goal, pose)
    out = controller.update(pose)
    assert out.u_tilde[2] == pytest.approx(0.5 * math.radians(-2.0))
    assert out.u[2] == pytest.approx(0.5 * math.radians(-2.0))


@pytest.mark.parametrize('goal', [Pose2D(math.nan, 0.0, 0.0), Pose2D(0.0, math.inf, 0.0),
                                  Pose2D(0.0, 0.0, math.nan)])
def test_non_finite_goal_is_rejected(goal):
    """A NaN or infinite goal raises ValueError and leaves the controller as it was."""
    controller = paper_controller()
    with pytest.raises(ValueError):
        controller.set_goal(goal, ORIGIN)
    assert controller.goal is None
    assert controller.update(ORIGIN).state is ControllerState.IDLE


def test_non_finite_pose_is_rejected():
    """A NaN pose (no odometry) raises instead of commanding NaN wheel speeds."""
    controller = paper_controller()
    controller.set_goal(Pose2D(1.0, 0.0, 0.0), ORIGIN)
    with pytest.raises(ValueError):
        controller.update(Pose2D(math.nan, 0.0, 0.0))


def test_auto_gain_is_the_exact_bound_per_goal():
    """With auto_gain, set_goal takes k_p = exact_kp_bound from where the robot is."""
    controller = paper_controller(kp=0.1, auto_gain=True)
    kp = controller.set_goal(Pose2D(1.0, 1.0, 1.0), ORIGIN)
    assert kp == pytest.approx(0.4714, abs=1e-4)
    assert controller.kp == kp
    start = Pose2D(0.3, -0.2, 2.0)
    goal = Pose2D(-1.0, 0.5, -2.5)
    assert controller.set_goal(goal, start) == pytest.approx(
        exact_kp_bound(controller.geometry, start, goal), rel=1e-12)
    assert controller.update(start).kp == controller.kp
    fixed = paper_controller(kp=0.1)
    assert fixed.set_goal(goal, start) == 0.1


def test_auto_gain_is_capped_for_a_close_goal():
    """
    A 1 cm goal allows k_p = r Psi_max / 0.01 m = 100 1/s by saturation; the cap holds 2.

    Such a gain would ring through the actuator lags; the cap is max_auto_kp.
    """
    geometry = SwerveGeometry.paper_robot()
    goal = Pose2D(0.01, 0.0, 0.0)
    assert exact_kp_bound(geometry, ORIGIN, goal) == pytest.approx(100.0, rel=1e-6)
    controller = paper_controller(auto_gain=True)
    assert controller.set_goal(goal, ORIGIN) == 2.0
    capped = paper_controller(auto_gain=True, max_auto_kp=0.7)
    assert capped.set_goal(goal, ORIGIN) == 0.7
    with pytest.raises(ValueError):
        ControllerConfig(max_auto_kp=0.0)


def test_auto_gain_drives_a_short_move_on_lagging_actuators_without_overshoot():
    """
    With auto gain a 1 cm move on the default plant (0.1 s drive lag, 100 Hz) is smooth.

    The robot reaches the goal tolerance and never passes the goal or flips its wheels.
    """
    geometry = SwerveGeometry.paper_robot()
    controller = paper_controller(auto_gain=True)
    goal = Pose2D(0.01, 0.0, 0.0)
    controller.set_goal(goal, ORIGIN)
    robot = SwervePlant(geometry, PlantConfig(), ORIGIN)
    for _ in range(300):
        out = controller.update(robot.pose, robot.steer_angles)
        robot.command(out.steer_angles, out.drive_speeds)
        robot.step(0.01)
        assert robot.pose.x <= goal.x + 1e-6
        assert not controller.steering.reversed
    assert controller.state is ControllerState.REACHED


def test_auto_gain_keeps_configured_kp_when_already_at_goal():
    """No error means no bound (infinite): the configured k_p stays."""
    controller = paper_controller(kp=0.3, auto_gain=True)
    assert controller.set_goal(Pose2D(1.0, 2.0, 0.5), Pose2D(1.0, 2.0, 0.5)) == 0.3


def test_steer_alignment_scale_is_cos_of_the_worst_error():
    """The scale is cos of the worst moving module's steer error, 0 beyond 90 deg."""
    commanded = np.radians([10.0, 20.0, 30.0])
    measured = np.radians([10.0, -10.0, 30.0])
    moving = np.array([True, True, True])
    assert steer_alignment_scale(commanded, measured, moving) == pytest.approx(
        math.cos(math.radians(30.0)))
    assert steer_alignment_scale(commanded, np.radians([10.0, 20.0, 125.0]),
                                 moving) == 0.0
    assert steer_alignment_scale(commanded, np.radians([10.0, 20.0, 125.0]),
                                 np.array([True, True, False])) == pytest.approx(1.0)
    assert steer_alignment_scale(np.array([math.pi - 0.1]), np.array([-math.pi + 0.1]),
                                 np.array([True])) == pytest.approx(math.cos(0.2))
    assert steer_alignment_scale(commanded, measured, np.zeros(3, dtype=bool)) == 1.0


def test_update_slows_the_drive_by_the_alignment_scale():
    """With measured steer angles 40 deg off, the drive is cos(40 deg) of the aligned one."""
    goal = Pose2D(1.0, 0.5, 0.3)
    aligned = paper_controller(kp=0.2)
    aligned.set_goal(goal, ORIGIN)
    reference = aligned.update(ORIGIN)
    lagging = paper_controller(kp=0.2)
    lagging.set_goal(goal, ORIGIN)
    measured = reference.steer_angles - np.radians([40.0, 0.0, 10.0, -20.0])
    out = lagging.update(ORIGIN, measured)
    np.testing.assert_allclose(out.drive_speeds,
                               reference.drive_speeds * math.cos(math.radians(40.0)))
    assert out.scale == pytest.approx(math.cos(math.radians(40.0)))
    assert (out.alignment, out.desaturation) == (pytest.approx(out.scale), 1.0)
    np.testing.assert_allclose(out.steer_angles, reference.steer_angles)


def test_output_reports_desaturation_and_alignment_apart():
    """A high gain is desaturated to Psi_max; alignment on top multiplies into the scale."""
    fast = paper_controller(kp=4.0)
    fast.set_goal(Pose2D(1.0, 1.0, 1.0), ORIGIN)
    saturated = fast.update(ORIGIN)
    # The paper's bound is 0.4714 at the start, so k_p = 4 needs a scale of 0.4714 / 4.
    assert saturated.desaturation == pytest.approx(0.4714045 / 4.0, rel=1e-5)
    assert saturated.alignment == 1.0
    assert np.max(np.abs(saturated.drive_speeds)) == pytest.approx(10.0)
    misaligned = saturated.steer_angles - np.radians([60.0, 0.0, 0.0, 0.0])
    out = fast.update(ORIGIN, misaligned)
    assert out.alignment == pytest.approx(0.5)
    assert out.scale == pytest.approx(out.desaturation * 0.5)


def test_icr_is_none_without_rotation_and_eq_1_with_it():
    """Same heading goal: omega = 0, no ICR. With a turn: ICR = (x - y_dot/w, y + x_dot/w)."""
    controller = paper_controller(kp=0.3)
    controller.set_goal(Pose2D(2.0, 1.0, 0.4), Pose2D(1.0, 1.0, 0.4))
    assert controller.update(Pose2D(1.0, 1.0, 0.4)).icr is None
    controller.set_goal(Pose2D(2.0, 1.0, 0.9), Pose2D(1.0, 1.0, 0.4))
    out = controller.update(Pose2D(1.0, 1.0, 0.4))
    x_dot, y_dot, omega = 0.3 * 1.0, 0.0, 0.3 * 0.5
    assert out.icr == pytest.approx((1.0 - y_dot / omega, 1.0 + x_dot / omega))


def test_desaturation_scale_is_one_below_the_limit_and_ratio_above():
    """The scale is min(1, r Psi_max / max |m_dot_i|): eq. 24 met uniformly."""
    fastest = max(np.hypot([0.3, 0.0], [0.4, -0.2]))   # |m_dot_i| = 0.5 and 0.2 m/s
    assert desaturation_scale(fastest, 1.0) == 1.0
    assert desaturation_scale(fastest, 0.25) == pytest.approx(0.5)


@settings(max_examples=60, deadline=None)
@given(geometries(), poses(), poses(), st.floats(0.5, 50.0))
def test_desaturated_commands_respect_psi_max_and_keep_the_direction(geometry, pose, goal, kp):
    """
    Every wheel <= Psi_max after desaturation; u_tilde stays parallel to k_p e (eq. 23).

    The module velocities are the rigid-body ones of u_tilde (so the ICR is unchanged) and
    the wheels just reach Psi_max whenever the scale is below one.
    """
    controller = MasterSlaveController(geometry, ControllerConfig(kp=kp, yaw_tolerance=0.0,
                                                                  position_tolerance=0.0))
    controller.set_goal(goal, pose)
    error = pose_error(goal, pose)
    if not np.any(error):
        return
    out = controller.update(pose)
    limit = geometry.max_wheel_speed
    assert np.max(np.abs(out.drive_speeds)) <= limit * (1.0 + 1e-9)
    assert 0.0 < out.scale <= 1.0
    np.testing.assert_allclose(out.u_tilde, out.scale * kp * error, rtol=1e-9, atol=1e-12)
    if out.scale < 1.0:
        assert np.max(np.abs(out.drive_speeds)) == pytest.approx(limit, rel=1e-9)
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    for (a, b), velocity in zip(geometry.positions, out.module_velocities):
        expected = out.u_tilde[:2] + out.u_tilde[2] * np.array([-(a * s + b * c), a * c - b * s])
        np.testing.assert_allclose(velocity, expected, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(geometries(), poses(), poses(), st.floats(0.05, 5.0))
def test_wheel_commands_do_not_depend_on_the_master(geometry, pose, goal, kp):
    """
    Any master gives the same module velocities: G^-1 (eq. 21) and eq. 5-8 about it.

    The master is a choice of coordinates for the one rigid motion x_dot = u_tilde.
    """
    outputs = []
    for master in range(geometry.module_count):
        robot = SwerveGeometry(geometry.names, geometry.positions, geometry.wheel_radius,
                               geometry.max_wheel_speed, master)
        controller = MasterSlaveController(robot, ControllerConfig(
            kp=kp, position_tolerance=0.0, yaw_tolerance=0.0))
        controller.set_goal(goal, pose)
        outputs.append(controller.update(pose))
    if outputs[0].module_velocities is None:
        return
    for out, master in zip(outputs, range(geometry.module_count)):
        np.testing.assert_allclose(out.module_velocities, outputs[0].module_velocities,
                                   atol=1e-9)
        np.testing.assert_allclose(out.u[:2], out.module_velocities[master], atol=1e-12)
        np.testing.assert_allclose(out.drive_speeds, outputs[0].drive_speeds, atol=1e-6)
