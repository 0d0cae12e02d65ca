"""
The motion commander: goals, paths, twists, cancels and preemptions, all within the limits.

The robot is the kinematic model x_dot = u_tilde (eq. 22) integrated here; wheel speeds
are computed in the test from u_tilde by the rigid body (eq. 3-8, 11).
"""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from strategies import geometries, poses

from swerve_icr_ros.core.controller import pose_error, steer_alignment_scale
from swerve_icr_ros.core.kinematics import (
    master_input_from_twist, rigid_point_velocities, SteerAngleOptimizer, SwerveGeometry,
    wheel_commands)
from swerve_icr_ros.core.plant import PlantConfig, SwervePlant
from swerve_icr_ros.core.se2 import Pose2D
from swerve_icr_ros.motion.commander import MotionCommander, MotionMode
from swerve_icr_ros.motion.config import MotionConfig
from swerve_icr_ros.motion.tracking import BodyTwistCommand

DT = 0.01


def wheel_speeds(geometry, theta, u_tilde):
    """Return |psi_i| of every module for u_tilde at heading theta."""
    c, s = math.cos(theta), math.sin(theta)
    out = []
    for a, b in geometry.positions:
        arm_x, arm_y = c * a - s * b, s * a + c * b
        out.append(math.hypot(u_tilde[0] - u_tilde[2] * arm_y, u_tilde[1] + u_tilde[2] * arm_x))
    return np.array(out) / geometry.wheel_radius


class Robot:
    """A kinematic robot under the commander, checking every command against the limits."""

    def __init__(self, geometry, commander, pose=(0.0, 0.0, 0.0)):
        """Start at ``pose`` at rest."""
        self.geometry, self.commander = geometry, commander
        self.x = np.array(pose, dtype=float)
        self.t = 0.0
        self.speeds = np.zeros(geometry.module_count)
        self.peak_change = 0.0

    @property
    def pose(self):
        """Return the pose now."""
        return Pose2D(*self.x.tolist())

    def run(self, seconds):
        """Advance ``seconds`` in steps of DT; return the last step."""
        step = None
        for _ in range(max(1, round(seconds / DT))):
            step = self.commander.update(self.pose, self.t)
            speeds = wheel_speeds(self.geometry, self.x[2], step.u_tilde)
            bound = self.commander.config.max_wheel_acceleration * DT
            self.peak_change = max(self.peak_change,
                                   float(np.max(np.abs(speeds - self.speeds))) / bound)
            assert np.all(speeds <= self.geometry.max_wheel_speed * (1 + 1e-9))
            self.speeds = speeds
            self.x = self.x + DT * step.u_tilde
            self.t += DT
        return step


events = st.one_of(
    st.tuples(st.just('goal'), poses(extent=2.0)),
    st.tuples(st.just('path'), st.lists(poses(extent=2.0), min_size=1, max_size=3)),
    st.tuples(st.just('twist'), st.tuples(st.floats(-1, 1), st.floats(-1, 1),
                                          st.floats(-2, 2))),
    st.tuples(st.just('stop'), st.none()))


@settings(max_examples=30, deadline=None)
@given(geometries(max_modules=6), st.lists(st.tuples(events, st.floats(0.05, 1.5)),
                                           min_size=1, max_size=5),
       st.sampled_from(['time_optimal', 'paper']))
def test_any_sequence_of_goals_paths_twists_and_cancels_keeps_the_limits(
        geometry, sequence, profile):
    config = MotionConfig(max_wheel_acceleration=20.0, motion_profile=profile,
                          path_speed=0.3, drive_lag=0.0)
    robot = Robot(geometry, MotionCommander(geometry, config, paper_kp=4.0))
    for (kind, value), seconds in sequence:
        commander = robot.commander
        if kind == 'goal':
            commander.go_to(value, robot.pose)
        elif kind == 'path':
            try:
                commander.follow_path(value, robot.pose)
            except ValueError:
                continue   # duplicate consecutive poses, rejected with a reason
        elif kind == 'twist':
            commander.set_velocity(BodyTwistCommand(*value), robot.t)
        else:
            commander.stop()
        robot.run(seconds)
    assert robot.peak_change <= 1.0 + 1e-9


def test_time_optimal_goal_arrives_on_its_reference_to_the_millimetre():
    geometry = SwerveGeometry.paper_robot()
    commander = MotionCommander(geometry, MotionConfig(drive_lag=0.0))
    robot = Robot(geometry, commander)
    trajectory = commander.go_to(Pose2D(1.0, 1.0, 1.0), robot.pose)
    # Planned within 98 % of both limits (profile_margin): slower than the 2.56 s bound,
    # well inside the 1.2 x.
    assert 2.56 < trajectory.duration < 1.05 * 2.56
    worst = 0.0
    while robot.t < trajectory.duration + 0.2:
        step = robot.run(DT)
        worst = max(worst, float(np.max(np.abs(step.error))))
    assert worst < 1e-3
    assert np.allclose(robot.x, (1.0, 1.0, 1.0), atol=1e-3)
    assert step.finished
    assert robot.peak_change <= 1.0 + 1e-9


def test_cmd_vel_timeout_decelerates_to_rest():
    geometry = SwerveGeometry.paper_robot()
    commander = MotionCommander(geometry, MotionConfig(cmd_vel_timeout=0.5))
    robot = Robot(geometry, commander)
    commander.set_velocity(BodyTwistCommand(0.3, 0.1, 0.2), 0.0)
    step = robot.run(0.45)
    assert step.mode is MotionMode.VELOCITY
    fastest = float(np.max(robot.speeds))
    assert fastest > 3.0
    robot.run(0.1)
    assert commander.mode is MotionMode.STOPPING
    # From |psi| = fastest at 20 rad/s^2: at rest within fastest / 20 s (plus one step).
    robot.run(fastest / 20.0 + 2 * DT)
    assert commander.mode is MotionMode.IDLE
    assert not np.any(robot.speeds)


def test_halt_is_immediate_and_a_twist_preempts_a_goal():
    geometry = SwerveGeometry.paper_robot()
    commander = MotionCommander(geometry, MotionConfig(drive_lag=0.0))
    robot = Robot(geometry, commander)
    commander.go_to(Pose2D(1.0, 1.0, 1.0), robot.pose)
    robot.run(1.0)
    commander.set_velocity(BodyTwistCommand(-0.2, 0.0, 0.0), robot.t)
    assert commander.mode is MotionMode.VELOCITY and commander.goal is None
    robot.run(0.5)
    commander.halt()
    step = commander.update(robot.pose, robot.t + DT)
    assert step.mode is MotionMode.IDLE and step.at_rest


def test_a_path_ends_at_its_last_pose():
    geometry = SwerveGeometry.paper_robot()
    commander = MotionCommander(geometry, MotionConfig(path_speed=0.2, drive_lag=0.0))
    robot = Robot(geometry, commander)
    trajectory = commander.follow_path([(0.4, 0.0, 0.0), (0.4, 0.3, 0.5)], robot.pose)
    assert len(trajectory.corner_times) == 1
    robot.run(trajectory.duration + 1.0)
    assert np.allclose(robot.x, (0.4, 0.3, 0.5), atol=1e-3)
    with pytest.raises(ValueError, match='empty'):
        commander.follow_path([], robot.pose)


class PlantLoop:
    """
    The commander driving the core plant (steer 0.05 s and 6 rad/s, drive 0.1 s) at 100 Hz.

    Wheels from u_tilde by eq. 21, 5-8, 11-12 and the robot-wide steer flip; the
    alignment scale of each cycle goes into the next. Every command is checked against
    Psi_max and a_max * dt from the previous one.
    """

    def __init__(self, geometry, config):
        """Start at the origin at rest."""
        self.geometry = geometry
        self.commander = MotionCommander(geometry, config)
        self.plant = SwervePlant(geometry, PlantConfig())
        self.steering = SteerAngleOptimizer(geometry.module_count)
        self.alignment, self.previous, self.k = 1.0, np.zeros(geometry.module_count), 0
        self.bound = config.max_wheel_acceleration * DT

    def step(self):
        """Run one cycle; return the plant's pose after it."""
        geometry, pose = self.geometry, self.plant.pose
        step = self.commander.update(pose, self.k * DT, self.alignment)
        u = master_input_from_twist(geometry.positions[geometry.master], pose.theta,
                                    step.u_tilde)
        velocities = rigid_point_velocities(geometry.points_from_master, pose.theta,
                                            complex(u[0], u[1]), u[2])
        speeds, angles = wheel_commands(velocities, pose.theta, geometry.wheel_radius)
        drive, steer = self.steering.optimize(speeds, angles)
        self.alignment = steer_alignment_scale(steer, self.plant.steer_angles,
                                               np.array(speeds) >= self.steering.hold_speed)
        assert np.all(np.abs(drive) <= geometry.max_wheel_speed * (1 + 1e-9))
        assert np.all(np.abs(np.abs(drive) - self.previous) <= self.bound * (1 + 1e-9))
        self.previous = np.abs(drive)
        self.plant.command(steer, drive)
        self.plant.step(DT)
        self.k += 1
        return self.plant.pose


def test_through_the_plant_with_lags_the_commands_keep_the_limits_and_arrive():
    """The paper's goal: every command within the limits; within 1 mm and 1 mrad at 6 s."""
    loop = PlantLoop(SwerveGeometry.paper_robot(), MotionConfig())
    goal = Pose2D(1.0, 1.0, 1.0)
    loop.commander.go_to(goal, loop.plant.pose)
    line = goal.as_array() / np.linalg.norm(goal.as_array())
    beyond = 0.0
    for _ in range(int(6.0 / DT)):
        beyond = max(beyond, -float(np.dot(pose_error(goal, loop.step()), line)))
    error = pose_error(goal, loop.plant.pose)
    assert math.hypot(error[0], error[1]) <= 1e-3 and abs(error[2]) <= 1e-3
    assert beyond <= 1e-3                          # no overshoot beyond 1 mm


def test_a_survey_path_through_the_plant_runs_straight_at_path_speed():
    """2 m, a 90 degree corner, 1 m at 2 in/s: the issue's path, through the lagging plant."""
    speed = 0.0508
    loop = PlantLoop(SwerveGeometry.paper_robot(), MotionConfig(path_speed=speed))
    trajectory = loop.commander.follow_path([(2.0, 0.0, 0.0), (2.0, 1.0, 0.0)],
                                            loop.plant.pose)
    corner, = trajectory.corner_times
    rows = []
    for _ in range(int((trajectory.duration + 2.0) / DT)):
        pose = loop.step()
        rows.append((loop.k * DT, pose.x, pose.y, pose.theta,
                     math.hypot(*loop.plant.body_twist[:2])))
    t, x, y, theta, linear = np.array(rows).T
    first = (x > 0.1) & (x < 1.9) & (t < corner)
    second = (y > 0.1) & (y < 0.9) & (t > corner)
    for on, cross_track in ((first, y), (second, x - 2.0)):
        assert math.sqrt(np.mean(cross_track[on] ** 2)) <= 1e-3
        assert np.max(np.abs(cross_track[on])) <= 2e-3
        assert np.all(np.abs(linear[on] - speed) <= 0.02 * speed)
        assert np.max(np.abs(theta[on])) <= 2e-3
    error = pose_error(Pose2D(2.0, 1.0, 0.0), loop.plant.pose)
    assert math.hypot(error[0], error[1]) <= 1e-3 and abs(error[2]) <= 1e-3
