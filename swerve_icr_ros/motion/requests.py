"""
What the robot is asked to do and which odometry it trusts: the records and the checks' data.

A request (goal pose or path) gets one :class:`GoalRecord` whose status follows
action_msgs' GoalStatus; :class:`SupervisorConfig` holds what a request and an odometry
message must meet (no ROS).
"""

from dataclasses import dataclass
import enum
from typing import Optional

import numpy as np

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
