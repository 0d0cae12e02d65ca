"""
One motion command per odometry message: goal, path or velocity, always within the limits.

A node only adapts: it hands over goals, paths, twists, cancels and safety stops, and
calls :meth:`MotionCommander.update` with every odometry message (pose and header stamp).
The result is the u_tilde to command, already desaturated and acceleration-limited; the
wheels follow from it through u = G^-1 u_tilde (eq. 21), the slaves (eq. 5-8) and eq. 11-12.

Modes: ``GOAL`` and ``PATH`` track a time-optimal reference (feed-forward plus feedback)
planned within (1 - ``profile_margin``) of Psi_max and a_max, or for a goal with
``motion_profile = 'paper'`` the paper's law u_tilde = k_p (x_d - x); ``VELOCITY``
follows a body twist until ``cmd_vel_timeout``; ``STOPPING`` decelerates to rest within
the limits (cancel, timeout, arrival) and then is ``IDLE``. Only :meth:`halt`
(odometry lost, disable, exit) stops at once. A new goal, path or twist takes over from
any mode, starting from the command in force, so a preemption is limited like any change.
"""

import dataclasses
from dataclasses import dataclass
import enum
import math
from typing import Optional, Sequence

import numpy as np

from swerve_icr_ros.core.controller import ControllerConfig, pose_error
from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.se2 import Pose2D
from swerve_icr_ros.motion.config import MotionConfig
from swerve_icr_ros.motion.limits import ChassisAccelerationLimiter
from swerve_icr_ros.motion.paths import waypoints_from_poses
from swerve_icr_ros.motion.time_optimal import TimeOptimalPlanner
from swerve_icr_ros.motion.tracking import BodyTwistCommand, ReferenceTracker
from swerve_icr_ros.motion.trajectory import Trajectory


class MotionMode(enum.Enum):
    """What the commander is doing."""

    IDLE = 'idle'
    GOAL = 'goal'
    PATH = 'path'
    VELOCITY = 'velocity'
    STOPPING = 'stopping'


@dataclass(frozen=True)
class MotionStep:
    """
    One cycle: the limited ``u_tilde`` to command and how it came about.

    ``desired`` is u_tilde before the limits; ``error`` = reference - pose (heading
    wrapped) while tracking, else None; ``finished`` is True once the reference has
    reached its end (the node then checks its tolerances); ``at_rest`` when the command
    is zero.
    """

    mode: MotionMode
    u_tilde: np.ndarray
    desired: np.ndarray
    reference: Optional[np.ndarray]
    error: Optional[np.ndarray]
    finished: bool
    at_rest: bool


class MotionCommander:
    """Goals, paths and velocity commands, acceleration-limited, for one robot (no ROS)."""

    def __init__(self, geometry: SwerveGeometry, config: MotionConfig = MotionConfig(),
                 paper_kp: float = ControllerConfig().kp, samples: int = 500):
        """
        Start idle at rest.

        The gain about a planned reference is ``config.tracking_kp``; ``paper_kp`` (1/s)
        is the gain of the paper's law (``motion_profile = 'paper'``), eq. 23.
        """
        self.geometry = geometry
        self.samples = samples
        self.limiter = ChassisAccelerationLimiter(geometry, config.max_wheel_acceleration)
        self.reconfigure(config, paper_kp)
        self.mode = MotionMode.IDLE
        self.tracker: Optional[ReferenceTracker] = None
        self.goal: Optional[Pose2D] = None
        self.twist: Optional[BodyTwistCommand] = None
        self._twist_stamp = -math.inf
        self._last_stamp: Optional[float] = None

    def reconfigure(self, config: MotionConfig, paper_kp: float) -> None:
        """Take new settings (run-time parameters); the next goal or path uses them."""
        if not (math.isfinite(paper_kp) and paper_kp > 0.0):
            raise ValueError(f'paper_kp must be a finite number > 0 (1/s), got {paper_kp}')
        geometry, samples = self.geometry, self.samples
        self.config = config
        self.kp = config.tracking_kp
        self.paper_kp = float(paper_kp)
        self.drive_lag = config.drive_lag
        self.limiter.max_wheel_acceleration = float(config.max_wheel_acceleration)
        # The reference uses (1 - margin) of both limits; the feedback has the rest.
        share = 1.0 - config.profile_margin
        planned = dataclasses.replace(geometry, max_wheel_speed=geometry.max_wheel_speed * share)
        acceleration = config.max_wheel_acceleration * share
        self._goal_planner = TimeOptimalPlanner(planned, acceleration, samples=samples)
        self._path_planner = TimeOptimalPlanner(planned, acceleration,
                                                path_speed=config.path_speed, samples=samples)

    def go_to(self, goal: Pose2D, pose: Pose2D) -> Optional[Trajectory]:
        """
        Drive to ``goal`` from ``pose`` (where the robot is now); return the plan.

        ``time_optimal``: the reference along the straight state-space line; ``paper``:
        eq. 23 about the goal (returns None). Raises ValueError for a pose not finite.
        """
        if not (goal.is_finite() and pose.is_finite()):
            raise ValueError(f'goal and pose must be finite, got {goal}, {pose}')
        self.goal = goal
        self.twist = None
        self.mode = MotionMode.GOAL
        if self.config.motion_profile == 'paper':
            self.tracker = None
            return None
        trajectory = self._goal_planner.plan_goal(pose.as_array(), goal.as_array())
        self.tracker = ReferenceTracker(trajectory, self.kp, self.drive_lag)
        return trajectory

    def follow_path(self, poses: Sequence, pose: Pose2D) -> Trajectory:
        """Follow ``poses`` from ``pose`` at ``path_speed``; raises ValueError for bad paths."""
        waypoints = waypoints_from_poses(poses, start=pose)
        trajectory = self._path_planner.plan(waypoints)
        end = trajectory.end
        self.goal = Pose2D(float(end[0]), float(end[1]), float(end[2]))
        self.twist = None
        self.tracker = ReferenceTracker(trajectory, self.kp, self.drive_lag)
        self.mode = MotionMode.PATH
        return trajectory

    def set_velocity(self, twist: BodyTwistCommand, stamp: float) -> None:
        """Follow a body twist (cmd_vel) received at ``stamp``; it preempts goals and paths."""
        self.twist = twist
        self._twist_stamp = float(stamp)
        self.tracker = None
        self.goal = None
        self.mode = MotionMode.VELOCITY

    def stop(self) -> None:
        """Decelerate to rest within the limits (cancel, cmd_vel timeout, arrival)."""
        self.tracker = None
        self.twist = None
        self.goal = None
        self.mode = MotionMode.STOPPING

    def halt(self) -> None:
        """Stop at once (safety: odometry lost, disable, exit): the command is zero now."""
        self.stop()
        self.mode = MotionMode.IDLE
        self.limiter.reset()

    def _desired(self, pose: Pose2D, stamp: float, alignment: float) -> tuple:
        """Return (desired u_tilde, reference, error, finished) of the current mode."""
        if self.mode is MotionMode.VELOCITY:
            if stamp - self._twist_stamp > self.config.cmd_vel_timeout:
                self.stop()
            else:
                return self.twist.u_tilde(pose.theta) * alignment, None, None, False
        if self.mode in (MotionMode.GOAL, MotionMode.PATH):
            if self.tracker is None:   # the paper's law, eq. 23
                error = pose_error(self.goal, pose)
                return self.paper_kp * error * alignment, self.goal.as_array(), error, True
            # The reference advances at the rate alignment, so its velocity (feed-forward)
            # is slowed; the feedback is not, so the wheels keep pointing where the
            # reference is and the steers go on turning there.
            step = self.tracker.update(pose, stamp, rate=alignment)
            return step.u_tilde, step.reference, step.error, step.finished
        return np.zeros(3), None, None, False

    def update(self, pose: Pose2D, stamp: float, alignment: float = 1.0) -> MotionStep:
        """
        Return the command for the odometry ``pose`` stamped ``stamp`` (s).

        ``alignment`` in [0, 1] is the steer-alignment scale of the last cycle: it slows
        the reference (goal, path) or scales the desired command (paper law, velocity)
        before the limits, so the commanded wheel speeds keep the acceleration bound
        (scaling the wheels afterwards would not).
        """
        if not (pose.is_finite() and math.isfinite(stamp)):
            raise ValueError(f'pose and stamp must be finite, got {pose}, {stamp}')
        alignment = min(1.0, max(0.0, float(alignment)))
        dt = 0.0 if self._last_stamp is None else stamp - self._last_stamp
        if self._last_stamp is None or stamp > self._last_stamp:
            self._last_stamp = stamp
        desired, reference, error, finished = self._desired(pose, stamp, alignment)
        u_tilde = self.limiter.limit(desired, pose.theta, dt)
        at_rest = not np.any(u_tilde)
        if self.mode is MotionMode.STOPPING and at_rest:
            self.mode = MotionMode.IDLE
        return MotionStep(self.mode, u_tilde, desired, reference, error, finished, at_rest)
