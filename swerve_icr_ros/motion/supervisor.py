"""
What the robot is asked to do, whether it may, and how each request ends (no ROS).

The :class:`Supervisor` stands between the requests a controller node receives (a goal
pose, a cancel) and the master-slave controller. It checks every request before it can move
the robot, and every odometry message before the controller sees it, and it keeps one
:class:`GoalRecord` per request whose status follows action_msgs' GoalStatus:
ACCEPTED -> EXECUTING -> SUCCEEDED, CANCELED or ABORTED; a request refused outright is
ABORTED at once with its reason.

Checks (each names its reason):

- a goal must be finite, in the odometry frame (or frameless), inside ``workspace``, not
  older than ``goal_max_age`` (a zero stamp means now), and there must be valid odometry
  when it arrives: nothing is queued for later;
- odometry must be in the odometry frame, finite, inside the workspace, and must not jump
  further than the wheels can carry the robot in the time between two messages (plus
  ``odometry_jump_margin``); a jump or a pose outside the workspace stops the robot and
  aborts the goal;
- odometry lost during a goal aborts it; when odometry returns the robot stays stopped
  until a new goal;
- a command that is not finite or over Psi_max (it cannot be, but a receiver never trusts
  its sender) is replaced by the stop and aborts the goal.
"""

from dataclasses import dataclass, replace
import enum
import math
import os
from typing import Optional, Sequence

import numpy as np

from swerve_icr_ros.core.controller import ControlOutput, MasterSlaveController
from swerve_icr_ros.core.parameters import check_ranges, parameter
from swerve_icr_ros.core.se2 import Pose2D


class GoalStatus(enum.IntEnum):
    """The status of a request, with action_msgs/GoalStatus's numbers."""

    UNKNOWN = 0
    ACCEPTED = 1
    EXECUTING = 2
    SUCCEEDED = 4
    CANCELED = 5
    ABORTED = 6


#: Statuses after which a request no longer moves the robot.
TERMINAL = (GoalStatus.SUCCEEDED, GoalStatus.CANCELED, GoalStatus.ABORTED)


@dataclass(frozen=True)
class SupervisorConfig:
    """Which requests and which odometry the controller trusts."""

    goal_max_age: float = parameter(
        1.0, 'a goal stamped longer ago than this (node clock) is rejected; a zero stamp '
        'means now', unit='s', low=0.0, high=3600.0)
    workspace: tuple = parameter(
        (-50.0, -50.0, 50.0, 50.0), '[x_min, y_min, x_max, y_max] in the odometry frame: '
        'goals outside are rejected, odometry outside stops the robot', unit='m',
        low=-1e6, high=1e6)
    odometry_jump_margin: float = parameter(
        0.05, 'odometry may move this much more than the wheels allow between two '
        'messages; a larger jump stops the robot', unit='m', low=0.0, high=100.0)

    def __post_init__(self):
        """Check the ranges and that the workspace is a non-empty rectangle."""
        check_ranges(self)
        w = self.workspace
        if len(w) != 4 or not (w[0] < w[2] and w[1] < w[3]):
            raise ValueError(f'parameter workspace must be [x_min, y_min, x_max, y_max] with '
                             f'min < max, got {list(w)}')

    def contains(self, x: float, y: float) -> bool:
        """Return whether (x, y) lies inside the workspace (edges included)."""
        w = self.workspace
        return w[0] <= x <= w[2] and w[1] <= y <= w[3]


@dataclass(frozen=True)
class GoalRecord:
    """One request and its fate: a random 16-byte id, its stamp (ns), status and reason."""

    goal_id: bytes
    stamp_ns: int
    kind: str
    status: GoalStatus
    reason: str = ''
    target: Optional[Pose2D] = None


def max_body_rates(geometry) -> tuple:
    """
    Return (the fastest base_link speed in m/s, the fastest turn in rad/s) the wheels allow.

    Two modules d apart move relative to each other at |omega| d, at most 2 r Psi_max, so
    |omega| <= 2 r Psi_max / d_max; base_link's origin moves at most r Psi_max plus
    |omega| times its distance to the nearest module.
    """
    v = geometry.max_ground_speed
    p = geometry.positions
    spread = max(np.linalg.norm(p[i] - p[j]) for i in range(len(p)) for j in range(i))
    omega = 2.0 * v / spread
    return v + omega * float(np.min(np.linalg.norm(p, axis=1))), omega


class Supervisor:
    """Checks requests and odometry, runs the controller, and keeps each request's status."""

    def __init__(self, controller: MasterSlaveController, config: SupervisorConfig,
                 odom_frame: str):
        """Start with no request and no odometry: the robot holds still."""
        self.controller = controller
        self.config = config
        self.odom_frame = odom_frame
        self.record: Optional[GoalRecord] = None
        self.odometry_valid = False
        self.rejected_odometry = 0
        self.aborted_commands = 0
        self._max_speed, self._max_turn = max_body_rates(controller.geometry)
        self._last_pose: Optional[Pose2D] = None
        self._last_stamp_ns: Optional[int] = None
        self._pending: Optional[GoalRecord] = None
        self._changes: list = []

    # ---- requests -----------------------------------------------------------------------

    def submit_goal(self, goal: Pose2D, frame: str, stamp_ns: int, now_ns: int,
                    orientation_norm: float = 1.0) -> GoalRecord:
        """
        Check a goal pose; accept it (it starts on the next odometry) or reject it.

        Returns its record: ACCEPTED, or ABORTED with the reason.
        """
        stamp_ns = stamp_ns or now_ns
        record = GoalRecord(os.urandom(16), stamp_ns, 'pose', GoalStatus.ACCEPTED,
                            target=goal)
        reason = self._goal_problem(goal, frame, stamp_ns, now_ns, orientation_norm)
        if reason:
            rejected = replace(record, status=GoalStatus.ABORTED, reason=f'rejected: {reason}')
            self._changes.append(rejected)
            return rejected
        self._end(GoalStatus.ABORTED, 'preempted by a new goal')
        self._pending = record
        self._changes.append(record)
        return record

    def _goal_problem(self, goal: Pose2D, frame: str, stamp_ns: int, now_ns: int,
                      orientation_norm: float) -> str:
        """Return why a goal cannot be accepted, or ''."""
        age = (now_ns - stamp_ns) * 1e-9
        if not goal.is_finite():
            return f'goal is not finite ({goal})'
        if orientation_norm < 1e-6:
            return 'goal orientation is a zero quaternion (no yaw)'
        if frame not in ('', self.odom_frame):
            return (f"goal frame '{frame}' is neither empty nor the odometry frame "
                    f"'{self.odom_frame}'")
        if not self.config.contains(goal.x, goal.y):
            return (f'goal ({goal.x:.6g}, {goal.y:.6g}) is outside the workspace '
                    f'{list(self.config.workspace)}')
        if abs(age) > self.config.goal_max_age:
            return (f'goal stamp is {age:.3g} s {"old" if age > 0 else "in the future"} '
                    f'(goal_max_age {self.config.goal_max_age:g} s)')
        if not self.odometry_valid:
            return 'no valid odometry: a goal is never queued for later'
        return ''

    def cancel(self) -> bool:
        """Drop the current request and stop; return whether there was one to cancel."""
        active = self._active()
        self._end(GoalStatus.CANCELED, 'canceled')
        return active

    def stop(self, reason: str) -> None:
        """Abort whatever is running (a safety stop, for example odometry lost)."""
        self._end(GoalStatus.ABORTED, reason)

    def _active(self) -> bool:
        """Return whether a request is accepted or executing."""
        return self._pending is not None or (
            self.record is not None and self.record.status not in TERMINAL)

    def _end(self, status: GoalStatus, reason: str) -> None:
        """End the pending or running request with ``status``; the robot stops."""
        for record in (self._pending, self.record):
            if record is not None and record.status not in TERMINAL:
                self.record = replace(record, status=status, reason=reason)
                self._changes.append(self.record)
        self._pending = None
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
        """No valid odometry any more: abort the request; only a new goal moves again."""
        if self.odometry_valid:
            self.odometry_valid = False
            self.stop('odometry lost')
        self._last_pose = None

    def update(self, pose: Pose2D, stamp_ns: int,
               measured_steer: Optional[Sequence[float]] = None) -> ControlOutput:
        """
        Answer one odometry message (already through :meth:`odometry_problem`).

        Returns the controller's output, or the stop if the odometry jumped, left the
        workspace, or the command would not be finite and within Psi_max.
        """
        jump = self._jump(pose, stamp_ns)
        self._last_pose, self._last_stamp_ns = pose, stamp_ns
        self.odometry_valid = True
        if jump:
            self.rejected_odometry += 1
            self.stop(jump)
            return self.controller.hold()
        if not self.config.contains(pose.x, pose.y):
            if self._active():
                self.stop(f'odometry ({pose.x:.4g}, {pose.y:.4g}) is outside the workspace')
            return self.controller.hold()
        if self._pending is not None:
            record, self._pending = self._pending, None
            self.controller.set_goal(record.target, pose)
            self.record = replace(record, status=GoalStatus.EXECUTING)
            self._changes.append(self.record)
        output = self.controller.update(pose, measured_steer)
        if not self._safe(output):
            self.aborted_commands += 1
            self.stop('the controller produced a non-finite or over-limit command')
            return self.controller.hold()
        if (self.record is not None and self.record.status is GoalStatus.EXECUTING
                and output.state.value == 'reached'):
            self.record = replace(self.record, status=GoalStatus.SUCCEEDED, reason='reached')
            self._changes.append(self.record)
        return output

    def _jump(self, pose: Pose2D, stamp_ns: int) -> str:
        """Return why ``pose`` cannot follow the last odometry, or ''."""
        if self._last_pose is None:
            return ''
        dt = max(0.0, (stamp_ns - self._last_stamp_ns) * 1e-9)
        margin = self.config.odometry_jump_margin
        moved = math.hypot(pose.x - self._last_pose.x, pose.y - self._last_pose.y)
        turned = abs(math.remainder(pose.theta - self._last_pose.theta, 2.0 * math.pi))
        if moved > self._max_speed * dt + margin or turned > self._max_turn * dt + margin:
            return (f'odometry jumped {moved:.3g} m, {turned:.3g} rad in {dt:.3g} s: more '
                    'than the wheels allow')
        return ''

    def _safe(self, output: ControlOutput) -> bool:
        """Return whether every command is finite and every drive within Psi_max."""
        limit = self.controller.geometry.max_wheel_speed * (1.0 + 1e-9)
        drive = np.asarray(output.drive_speeds, dtype=float)
        steer = np.asarray(output.steer_angles, dtype=float)
        return bool(np.all(np.isfinite(drive)) and np.all(np.isfinite(steer))
                    and np.all(np.abs(drive) <= limit))
