"""
The controller's brain without ROS: checks every request and odometry, then drives.

The :class:`Supervisor` stands between what a controller node receives (goal poses, paths,
velocity commands, cancels) and the robot. It checks each request before it can move the
robot and each odometry message before it is used, keeps one
:class:`~swerve_icr_ros.motion.requests.GoalRecord` per goal or path (ACCEPTED ->
EXECUTING -> SUCCEEDED, CANCELED or ABORTED; a refusal is ABORTED at once with its
reason), and turns each odometry message into wheel commands: the
:class:`~swerve_icr_ros.motion.commander.MotionCommander` gives the acceleration-limited
state velocity u_tilde, the master-slave controller the wheels (eq. 21, 5-8, 11-12).

Checks (each names its reason):

- a goal or path must be finite, in the odometry frame (or frameless), inside
  ``workspace``, not older than ``goal_max_age`` (a zero stamp means now), and there must be
  valid odometry when it arrives: nothing is queued for later;
- a velocity command must be finite; it preempts a goal or path (ABORTED);
- odometry must be in the odometry frame, finite, inside the workspace, and must not jump
  further than the wheels can carry the robot between two messages (plus
  ``odometry_jump_margin``); a jump or a pose outside the workspace stops the robot at once
  and aborts the goal;
- odometry lost during a goal aborts it (at once); when odometry returns the robot stays
  stopped until a new request;
- a command that is not finite or over Psi_max (it cannot be, but a receiver never trusts
  its sender) is replaced by the stop and aborts the goal.

Arrival, cancel and preemption keep within ``max_wheel_acceleration``; the safety stops
(:meth:`Supervisor.halt`) are immediate.
"""

from dataclasses import replace
import math
import os
from typing import Optional, Sequence

import numpy as np

from swerve_icr_ros.core.controller import (ControllerState, ControlOutput,
                                            MasterSlaveController, pose_error,
                                            steer_alignment_scale)
from swerve_icr_ros.core.se2 import Pose2D, wrap_angle
from swerve_icr_ros.motion.commander import MotionCommander, MotionMode
from swerve_icr_ros.motion.config import MotionConfig
from swerve_icr_ros.motion.paths import waypoints_from_poses
from swerve_icr_ros.motion.requests import (GoalRecord, GoalStatus, max_body_rates,
                                            SupervisorConfig, TERMINAL)
from swerve_icr_ros.motion.tracking import BodyTwistCommand

__all__ = ['GoalStatus', 'Supervisor', 'SupervisorConfig']

#: A planned goal has settled once no wheel is commanded, nor would be asked by k_p e about
#: the goal, faster than this (rad/s): under 1 mm/s at every wheel (e < 0.33 mm at k_p = 3).
SETTLED_WHEEL_SPEED = 0.01

#: The longest settling on a reached goal, in time constants 1/k_p of the feedback.
SETTLE_TIME_CONSTANTS = 10.0


class Supervisor:
    """Checks requests and odometry, drives, and keeps each request's status."""

    def __init__(self, controller: MasterSlaveController, config: SupervisorConfig,
                 motion: MotionConfig, odom_frame: str):
        """Start with no request and no odometry: the robot holds still."""
        self.controller = controller
        self.config = config
        self.odom_frame = odom_frame
        self.motion = MotionCommander(controller.geometry, motion, controller.config.kp)
        self.record: Optional[GoalRecord] = None
        self.odometry_valid = False
        self.rejected_odometry = 0
        self.aborted_commands = 0
        self.fault = ''
        self._max_speed, self._max_turn = max_body_rates(controller.geometry)
        self._last_pose: Optional[Pose2D] = None
        self._last_stamp_ns: Optional[int] = None
        self._pending: Optional[tuple] = None   # (record, poses of a path or None)
        self._alignment = 1.0
        self._changes: list = []
        self._settle_until: Optional[float] = None   # stamp (s) that ends the settling

    # ---- requests -----------------------------------------------------------------------

    def submit_goal(self, goal: Pose2D, frame: str, stamp_ns: int, now_ns: int,
                    orientation_norm: float = 1.0) -> GoalRecord:
        """Check a goal pose; accept it (it starts on the next odometry) or reject it."""
        problem = ''
        if orientation_norm < 1e-6:
            problem = 'goal orientation is a zero quaternion (no yaw)'
        return self._submit('goal', [goal], [frame], stamp_ns, now_ns, problem)

    def submit_path(self, poses: Sequence[Pose2D], frames: Sequence[str], stamp_ns: int,
                    now_ns: int) -> GoalRecord:
        """Check a path (its header frame first, then each pose's); accept or reject it."""
        problem = '' if poses else 'path is empty: it needs at least one pose'
        return self._submit('path', list(poses), list(frames), stamp_ns, now_ns, problem)

    def _submit(self, kind: str, poses: list, frames: list, stamp_ns: int, now_ns: int,
                problem: str) -> GoalRecord:
        """Judge a goal or path; the accepted one waits for the next odometry message."""
        stamp_ns = stamp_ns or now_ns
        record = GoalRecord(os.urandom(16), stamp_ns, kind, GoalStatus.ACCEPTED,
                            target=poses[-1] if poses else None)
        problem = problem or self._request_problem(kind, poses, frames, stamp_ns, now_ns)
        if problem:
            rejected = replace(record, status=GoalStatus.ABORTED, reason=f'rejected: {problem}')
            self._changes.append(rejected)
            return rejected
        self._end(GoalStatus.ABORTED, f'preempted by a new {kind}')
        self._pending = (record, poses if kind == 'path' else None)
        self._changes.append(record)
        return record

    def _request_problem(self, kind: str, poses: list, frames: list, stamp_ns: int,
                         now_ns: int) -> str:
        """Return why a goal or path cannot be accepted, or ''."""
        for frame in frames:
            if frame not in ('', self.odom_frame):
                return (f"{kind} frame '{frame}' is neither empty nor the odometry frame "
                        f"'{self.odom_frame}'")
        for k, pose in enumerate(poses):
            where = 'goal' if kind == 'goal' else f'path pose {k}'
            if not pose.is_finite():
                return f'{where} is not finite ({pose})'
            if not self.config.contains(pose.x, pose.y):
                return (f'{where} ({pose.x:.6g}, {pose.y:.6g}) is outside the workspace '
                        f'{list(self.config.workspace)}')
        if kind == 'path':
            try:
                waypoints_from_poses([p.as_array() for p in poses])
            except ValueError as error:
                return str(error)
        age = (now_ns - stamp_ns) * 1e-9
        if abs(age) > self.config.goal_max_age:
            return (f'{kind} stamp is {age:.3g} s {"old" if age > 0 else "in the future"} '
                    f'(goal_max_age {self.config.goal_max_age:g} s)')
        if not self.odometry_valid:
            return 'no valid odometry: a request is never queued for later'
        return ''

    def submit_twist(self, vx: float, vy: float, omega: float) -> str:
        """Drive at a body twist (cmd_vel); return '' or why it was refused."""
        try:
            twist = BodyTwistCommand(vx, vy, omega)
        except ValueError as error:
            return str(error)
        self._end(GoalStatus.ABORTED, 'preempted by cmd_vel')
        stamp = (self._last_stamp_ns or 0) * 1e-9   # the odometry's clock, as update's
        self.motion.set_velocity(twist, stamp)
        return ''

    def cancel(self) -> bool:
        """Drop the current request and decelerate to rest; return whether there was one."""
        active = self._active() or self.motion.mode is MotionMode.VELOCITY
        self._end(GoalStatus.CANCELED, 'canceled')
        return active

    def halt(self, reason: str) -> None:
        """Safety stop: zero command at once, and the running request ABORTED."""
        self._end(GoalStatus.ABORTED, reason)
        self.motion.halt()

    def executing(self, goal: Pose2D) -> bool:
        """Return whether ``goal`` is the goal accepted or being driven to right now."""
        if self._pending is not None:
            return self._pending[0].target == goal
        return (self.record is not None and self.record.status not in TERMINAL
                and self.record.target == goal)

    def _active(self) -> bool:
        """Return whether a goal or path is accepted or executing."""
        return self._pending is not None or (
            self.record is not None and self.record.status not in TERMINAL)

    def _end(self, status: GoalStatus, reason: str) -> None:
        """End the pending or running request with ``status``; decelerate to rest."""
        pending = self._pending[0] if self._pending is not None else None
        for record in (pending, self.record):
            if record is not None and record.status not in TERMINAL:
                self.record = replace(record, status=status, reason=reason)
                self._changes.append(self.record)
        self._pending = None
        self._settle_until = None
        if self.motion.mode is not MotionMode.IDLE:
            self.motion.stop()
        self.controller.clear_goal()

    def changes(self) -> list:
        """Return the records whose status changed since the last call (oldest first)."""
        changes, self._changes = self._changes, []
        return changes

    # ---- odometry -----------------------------------------------------------------------

    def odometry_problem(self, pose: Pose2D, frame: str) -> str:
        """Return why this odometry cannot be used at all ('' if it can)."""
        if frame != self.odom_frame:
            return f"odometry frame '{frame}' is not '{self.odom_frame}'"
        if not pose.is_finite():
            return f'odometry pose is not finite ({pose})'
        return ''

    def odometry_lost(self) -> None:
        """No valid odometry any more: stop at once; only a new request moves again."""
        if self.odometry_valid or self.motion.mode is not MotionMode.IDLE:
            self.odometry_valid = False
            self.halt('odometry lost')
        self._last_pose = None

    def update(self, pose: Pose2D, stamp_ns: int,
               measured_steer: Optional[Sequence[float]] = None) -> ControlOutput:
        """
        Answer one odometry message (already through :meth:`odometry_problem`).

        Returns the wheel commands, or the stop if the odometry jumped, left the workspace,
        or the command would not be finite and within Psi_max.
        """
        jump = self._jump(pose, stamp_ns)
        self._last_pose, self._last_stamp_ns = pose, stamp_ns
        self.odometry_valid = True
        if jump:
            self.rejected_odometry += 1
            self.halt(jump)
            return self.controller.hold()
        if not self.config.contains(pose.x, pose.y):
            if self._active() or self.motion.mode is not MotionMode.IDLE:
                self.halt(f'odometry ({pose.x:.4g}, {pose.y:.4g}) is outside the workspace')
            return self.controller.hold()
        if self._pending is not None:
            self._start(pose)
        try:
            output = self._drive(pose, stamp_ns * 1e-9, measured_steer)
        except ValueError as error:   # a planner or limiter refusing what it was given
            output = None
            reason = f'the motion failed: {error}'
        else:
            reason = 'the controller produced a non-finite or over-limit command'
        if output is None or not self._safe(output):
            self.aborted_commands += 1
            self.fault = reason   # an ERROR until a new request starts
            self.halt(reason)
            return self.controller.hold()
        return output

    def _start(self, pose: Pose2D) -> None:
        """Start the accepted goal or path from ``pose``, where the robot is now."""
        (record, path), self._pending = self._pending, None
        self.fault = ''
        goal = record.target
        self.motion.paper_kp = self.controller.set_goal(goal, pose)
        if path is None:
            self.motion.go_to(goal, pose)
        else:
            self.motion.follow_path([p.as_array() for p in path], pose)
            end = self.motion.goal
            self.controller.goal = end   # the tolerances apply to where the path ends
        self.record = replace(record, status=GoalStatus.EXECUTING)
        self._changes.append(self.record)

    def _drive(self, pose: Pose2D, stamp: float,
               measured_steer: Optional[Sequence[float]]) -> ControlOutput:
        """Run the motion commander and the controller's wheels for one cycle."""
        step = self.motion.update(pose, stamp, self._alignment)
        state = ControllerState.IDLE
        if self.motion.mode in (MotionMode.GOAL, MotionMode.PATH):
            state = ControllerState.TRACKING
            error = pose_error(self.motion.goal, pose)
            if step.finished and self.controller.goal_reached(error):
                self._succeed(stamp)
                state = ControllerState.REACHED
        elif self.record is not None and self.record.status is GoalStatus.SUCCEEDED:
            state = ControllerState.REACHED
        self.controller.state = state
        error = step.error if step.error is not None else np.zeros(3)
        if step.at_rest:
            output = replace(self.controller.hold(), state=state, error=error)
        else:
            output = self.controller.wheels(pose, step.u_tilde, None, error,
                                            ControllerState.TRACKING
                                            if state is ControllerState.IDLE else state)
        if self._settle_until is not None and (
                stamp >= self._settle_until or self._settled(pose, output)):
            self._settle_until = None   # settled on the goal: come to rest from here
            self.motion.stop()
        # The next cycle slows the motion while a wheel points away from its command. Every
        # wheel counts while the robot is asked to move, also when this cycle's command is
        # zero (held angles are where the wheels were last sent): judging only the wheels
        # that turn now would let the scale chatter between 0 and 1 at rest.
        self._alignment = 1.0
        if measured_steer is not None and self.controller.config.steer_alignment:
            asked = self.motion.mode in (MotionMode.GOAL, MotionMode.PATH, MotionMode.VELOCITY)
            moving = np.full(len(output.steer_angles), asked)
            self._alignment = steer_alignment_scale(output.steer_angles,
                                                    np.asarray(measured_steer), moving)
        return replace(output, alignment=self._alignment)

    def _succeed(self, stamp: float) -> None:
        """
        Mark the goal or path SUCCEEDED; settle on it (a planned reference) or come to rest.

        The paper's law stops inside the tolerances (its REACHED). A planned reference
        keeps its feedback about the end pose until every commanded |psi_i| is at most
        :data:`SETTLED_WHEEL_SPEED` and so would be the feedback about the goal itself (the
        error has decayed as exp(-k_p t) to well under a millimetre), or for at most
        :data:`SETTLE_TIME_CONSTANTS` / k_p s, then comes to rest.
        """
        if self.record is not None and self.record.status is GoalStatus.EXECUTING:
            self.record = replace(self.record, status=GoalStatus.SUCCEEDED, reason='reached')
            self._changes.append(self.record)
            if self.motion.tracker is not None:
                self._settle_until = stamp + SETTLE_TIME_CONSTANTS / self.motion.kp
        if self.motion.tracker is None:
            self.motion.stop()

    def _settled(self, pose: Pose2D, output: ControlOutput) -> bool:
        """
        Return whether the robot has settled on its goal.

        Every commanded |psi_i| and every |psi_i| the feedback k_p e about the goal itself
        would ask for are at most :data:`SETTLED_WHEEL_SPEED`; the latter is bounded by
        k_p (|e_xy| + |e_theta| rho_max) / r, rho_max the farthest module from base_link.
        (The commands alone are not enough: with ``drive_lag`` the feedback compares the
        pose with where lagging drives would be, which may be millimetres short of it.)
        """
        if np.max(np.abs(output.drive_speeds)) > SETTLED_WHEEL_SPEED:
            return False
        g = self.controller.geometry
        e = pose_error(self.motion.goal, pose)
        reach = float(np.max(np.linalg.norm(g.positions, axis=1)))
        asked = self.motion.kp * (math.hypot(e[0], e[1]) + abs(e[2]) * reach) / g.wheel_radius
        return asked <= SETTLED_WHEEL_SPEED

    def _jump(self, pose: Pose2D, stamp_ns: int) -> str:
        """Return why ``pose`` cannot follow the last odometry, or ''."""
        if self._last_pose is None:
            return ''
        dt = max(0.0, (stamp_ns - self._last_stamp_ns) * 1e-9)
        margin = self.config.odometry_jump_margin
        moved = math.hypot(pose.x - self._last_pose.x, pose.y - self._last_pose.y)
        turned = abs(float(wrap_angle(pose.theta - self._last_pose.theta)))
        if moved > self._max_speed * dt + margin or turned > self._max_turn * dt + margin:
            return (f'odometry jumped {moved:.3g} m, {turned:.3g} rad in {dt:.3g} s: more '
                    'than the wheels allow')
        return ''

    def _safe(self, output: ControlOutput) -> bool:
        """Return whether every command is finite and every drive within Psi_max."""
        limit = self.controller.geometry.max_wheel_speed * (1.0 + 1e-9)
        # Plain floats: numpy's reductions cost more than the check on a few wheels.
        return (all(abs(v) <= limit for v in output.drive_speeds.tolist())   # NaN fails
                and all(math.isfinite(a) for a in output.steer_angles.tolist()))

    def reconfigure(self, controller_config, motion_config: MotionConfig) -> None:
        """Take run-time parameter changes: gains, tolerances, profile, path speed."""
        self.controller.config = controller_config
        self.motion.reconfigure(motion_config, controller_config.kp)
