"""
Paths as lists of poses (nav_msgs/Path-like) turned into state-space waypoints, validated.

The waypoints are the poses themselves in (x, y, theta), each heading unwrapped from the
last by the wrapped difference, so every segment turns the short way. Along a segment
:mod:`swerve_icr_ros.motion.time_optimal` moves on a straight state-space line, so the
heading goes from one pose's orientation to the next in proportion to the arc length.
"""

import math
from typing import Optional, Sequence

import numpy as np

from swerve_icr_ros.core.se2 import Pose2D, wrap_angle

#: Two consecutive poses closer than this in position (m) and heading (rad) are the same.
SAME_POSE = 1e-9


def _as_triple(pose) -> tuple:
    """Return (x, y, theta) of a :class:`Pose2D` or a 3-sequence."""
    if isinstance(pose, Pose2D):
        return (pose.x, pose.y, pose.theta)
    x, y, theta = pose
    return (float(x), float(y), float(theta))


def _same(a: Sequence[float], b: Sequence[float]) -> bool:
    """Return True when two (x, y, theta) are one pose within :data:`SAME_POSE`."""
    return (math.hypot(a[0] - b[0], a[1] - b[1]) <= SAME_POSE
            and abs(wrap_angle(float(a[2] - b[2]))) <= SAME_POSE)


def waypoints_from_poses(poses: Sequence, start: Optional[Pose2D] = None) -> np.ndarray:
    """
    Return the (m, 3) state-space waypoints through ``poses``, from ``start`` if given.

    ``start`` (where the robot is) is put first unless it is the first pose already.
    Raises ValueError naming the problem: an empty path, a pose that is not finite, two
    consecutive poses that are the same point and heading (a segment of length zero has
    no direction to move along).
    """
    triples = [_as_triple(p) for p in poses]
    if not triples:
        raise ValueError('path is empty: it needs at least one pose')
    for k, triple in enumerate(triples):
        if not all(math.isfinite(v) for v in triple):
            raise ValueError(f'path pose {k} is not finite: {triple}')
    for k in range(len(triples) - 1):
        if _same(triples[k], triples[k + 1]):
            raise ValueError(f'path poses {k} and {k + 1} are the same point and heading '
                             f'{triples[k]}: remove the duplicate')
    if start is not None:
        first = _as_triple(start)
        if not all(math.isfinite(v) for v in first):
            raise ValueError(f'start pose is not finite: {first}')
        if not _same(first, triples[0]):
            triples.insert(0, first)
    points = np.array(triples, dtype=float)
    points[0, 2] = wrap_angle(float(points[0, 2]))
    for k in range(1, len(points)):
        points[k, 2] = points[k - 1, 2] + wrap_angle(float(points[k, 2] - points[k - 1, 2]))
    return points


def check_workspace(waypoints: np.ndarray, workspace: Sequence[float]) -> None:
    """
    Raise ValueError naming the first waypoint outside [x_min, y_min, x_max, y_max].

    The rectangle is convex, so when every waypoint is inside, every straight segment
    between them is too (base_link only: the modules may reach beyond it).
    """
    x_min, y_min, x_max, y_max = (float(v) for v in workspace)
    for k, (x, y, _) in enumerate(np.asarray(waypoints, dtype=float)):
        if not (x_min <= x <= x_max and y_min <= y <= y_max):
            raise ValueError(f'waypoint {k} at ({x:.3f}, {y:.3f}) m is outside the workspace '
                             f'[{x_min}, {y_min}, {x_max}, {y_max}]')
