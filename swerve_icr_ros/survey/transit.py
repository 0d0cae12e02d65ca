"""
Moves over clean floor before the survey: the wheel-clearance check and the ring route.

Only wheels matter here (the sensor may pass over anything). A wheel is a disc of radius
c around its module's contact point; it is clear of the area when its centre is farther
than c from the area (a convex polygon). The *ring* is the area's bounding box grown by
R = max_i |p_i| + c + margin on every side: with base_link on or outside the ring, no
wheel reaches the area at any heading, so the robot may turn there. Routes run start ->
ring -> along the ring -> the first lane's start, and every leg is checked by sampling.
"""

import math

import numpy as np

from swerve_icr_ros.core.se2 import Pose2D, rotation, wrap_angle


class SurveyPlanError(ValueError):
    """No safe survey plan exists for this input; the message names the reason."""


def distance_to_polygon(polygon: np.ndarray, points: np.ndarray) -> np.ndarray:
    """
    Return the distance from each (x, y) row of ``points`` to a convex polygon (0 inside).

    ``polygon`` (k, 2) counter-clockwise. Inside means left of (or on) every edge; outside,
    the distance is the least distance to an edge segment.
    """
    a = polygon[None, :, :]
    edge = np.roll(polygon, -1, axis=0)[None, :, :] - a
    rel = points[:, None, :] - a
    cross = edge[..., 0] * rel[..., 1] - edge[..., 1] * rel[..., 0]
    inside = np.all(cross >= 0.0, axis=1)
    along = np.clip(np.sum(rel * edge, axis=2) / np.sum(edge * edge, axis=2), 0.0, 1.0)
    gap = rel - along[..., None] * edge
    distance = np.min(np.hypot(gap[..., 0], gap[..., 1]), axis=1)
    return np.where(inside, 0.0, distance)


def leg_poses(start: Pose2D, end: Pose2D, step: float, reach: float,
              turn: float = None) -> np.ndarray:
    """
    Return (k, 3) poses along a leg: position linear, heading linear by ``turn``.

    ``turn`` defaults to the short way, wrap(end - start). Samples are close enough that
    no point within ``reach`` of base_link moves more than ``step`` between two.
    """
    if turn is None:
        turn = float(wrap_angle(end.theta - start.theta))
    travel = math.hypot(end.x - start.x, end.y - start.y) + abs(turn) * reach
    s = np.linspace(0.0, 1.0, max(2, int(math.ceil(travel / step)) + 1))
    return np.column_stack([start.x + s * (end.x - start.x), start.y + s * (end.y - start.y),
                            start.theta + s * turn])


def wheel_points(poses: np.ndarray, wheels: np.ndarray) -> np.ndarray:
    """Return (k * n, 2) wheel contact points in odom for (k, 3) poses and (n, 2) wheels."""
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    x = poses[:, 0:1] + c * wheels[None, :, 0] - s * wheels[None, :, 1]
    y = poses[:, 1:2] + s * wheels[None, :, 0] + c * wheels[None, :, 1]
    return np.column_stack([x.ravel(), y.ravel()])


def leg_is_clear(polygon, start: Pose2D, end: Pose2D, wheels: np.ndarray, radius: float,
                 step: float = 0.002) -> bool:
    """
    Return True when no wheel disc touches the area ``polygon`` anywhere along the leg.

    A half turn has no short way: both ways round must be clear, since a path follower
    may take either.
    """
    reach = float(np.max(np.hypot(wheels[:, 0], wheels[:, 1])))
    turn = float(wrap_angle(end.theta - start.theta))
    turns = (math.pi, -math.pi) if abs(turn) > math.pi - 1e-6 else (turn,)
    return all(np.all(distance_to_polygon(polygon, wheel_points(
        leg_poses(start, end, step, reach, t), wheels)) > radius) for t in turns)


def pose_wheels_clear(polygon, pose: Pose2D, wheels: np.ndarray, radius: float) -> np.ndarray:
    """Return, per wheel, whether its disc at ``pose`` is clear of the area."""
    points = np.array([pose.x, pose.y]) + wheels @ rotation(pose.theta).T
    return distance_to_polygon(polygon, points) > radius


def _ring_corners(ring) -> list:
    x0, y0, x1, y1 = ring
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def _perimeter_position(ring, point) -> float:
    """Return the counter-clockwise arc length from (x0, y0) to a point on the ring."""
    x0, y0, x1, y1 = ring
    w, h = x1 - x0, y1 - y0
    x, y = point
    if abs(y - y0) < 1e-9:
        return x - x0
    if abs(x - x1) < 1e-9:
        return w + (y - y0)
    if abs(y - y1) < 1e-9:
        return w + h + (x1 - x)
    return 2.0 * w + h + (y1 - y)


def closest_on_ring(ring, point) -> tuple:
    """Return the point of the ring's boundary closest to ``point`` (inside or outside)."""
    x0, y0, x1, y1 = ring
    x, y = point
    if x0 < x < x1 and y0 < y < y1:
        gaps = [x - x0, x1 - x, y - y0, y1 - y]
        side = int(np.argmin(gaps))
        return [(x0, y), (x1, y), (x, y0), (x, y1)][side]
    return (min(max(x, x0), x1), min(max(y, y0), y1))


def ring_walks(ring, a, b) -> list:
    """Return both ways along the ring from a to b, each a list of points a, corners, b."""
    x0, y0, x1, y1 = ring
    perimeter = 2.0 * ((x1 - x0) + (y1 - y0))
    sa, sb = _perimeter_position(ring, a), _perimeter_position(ring, b)
    corners = list(zip([0.0, x1 - x0, (x1 - x0) + (y1 - y0), 2 * (x1 - x0) + (y1 - y0)],
                       _ring_corners(ring)))
    ccw_span = (sb - sa) % perimeter
    ccw = sorted(((s - sa) % perimeter, c) for s, c in corners
                 if 1e-9 < (s - sa) % perimeter < ccw_span - 1e-9)
    cw = sorted(((sa - s) % perimeter, c) for s, c in corners
                if 1e-9 < (sa - s) % perimeter < perimeter - ccw_span - 1e-9)
    return [[a] + [c for _, c in ccw] + [b], [a] + [c for _, c in cw] + [b]]


def with_headings(points: list, start_yaw: float, end_yaw: float, turn_from: int) -> list:
    """
    Return Pose2Ds through ``points``: start_yaw up to index ``turn_from``, then a turn.

    The heading turns the short way, linearly in arc length from ``points[turn_from]`` to
    the last point.
    """
    lengths = [0.0] + [math.dist(p, q) for p, q in zip(points, points[1:])]
    arc = np.cumsum(lengths)
    turn_length = arc[-1] - arc[turn_from]
    turn = float(wrap_angle(end_yaw - start_yaw))
    poses = []
    for p, s in zip(points, arc):
        fraction = 1.0 if turn_length <= 0.0 else max(0.0, (s - arc[turn_from]) / turn_length)
        poses.append(Pose2D(float(p[0]), float(p[1]),
                            float(wrap_angle(start_yaw + fraction * turn))))
    return poses


def _dedupe(points: list) -> list:
    kept = [points[0]]
    for p in points[1:]:
        if math.dist(p, kept[-1]) > 1e-9:
            kept.append(p)
    return kept


def ring_exit(ring, point, direction) -> tuple:
    """Return where the ray from ``point`` along ``direction`` leaves the ring's box."""
    x, y = point
    if not (ring[0] < x < ring[2] and ring[1] < y < ring[3]):
        return (x, y)
    steps = []
    for p, d, (lo, hi) in ((x, direction[0], (ring[0], ring[2])),
                           (y, direction[1], (ring[1], ring[3]))):
        if abs(d) > 1e-12:
            steps.append(((hi if d > 0 else lo) - p) / d)
    t = min(steps)
    return (x + t * direction[0], y + t * direction[1])


def route_outside(polygon, start: Pose2D, goal: Pose2D, wheels: np.ndarray, radius: float,
                  margin: float, lane_direction=None) -> list:
    """
    Return the shortest clear route of poses from ``start`` to ``goal`` over clean floor.

    Candidates: the straight leg, and both ways round the ring (turning only on or outside
    it) to the ring point closest to the goal, or (with ``lane_direction``) to where the
    lane's line, followed back from the goal, leaves the ring; every wheel keeps
    ``margin`` beyond its contact radius from the area. Raise :class:`SurveyPlanError`
    when the start puts a wheel on the area or no candidate keeps every wheel off it.
    """
    clear = pose_wheels_clear(polygon, start, wheels, radius)
    if not np.all(clear):
        raise SurveyPlanError(f'the start pose ({start.x:.3f}, {start.y:.3f}, '
                              f'{start.theta:.3f}) puts wheel {int(np.argmin(clear))} on '
                              f'the area: start on clean floor outside it')
    reach = float(np.max(np.hypot(wheels[:, 0], wheels[:, 1])))
    grow = reach + radius + margin
    low, high = polygon.min(axis=0) - grow, polygon.max(axis=0) + grow
    ring = (low[0], low[1], high[0], high[1])
    xy_start, xy_goal = (start.x, start.y), (goal.x, goal.y)
    inside = ring[0] < start.x < ring[2] and ring[1] < start.y < ring[3]
    candidates = [[start, goal]]
    entries = [closest_on_ring(ring, xy_goal)]
    if lane_direction is not None:
        entries.append(ring_exit(ring, xy_goal, (-lane_direction[0], -lane_direction[1])))
    walks = [w for entry in entries
             for w in ring_walks(ring, closest_on_ring(ring, xy_start), entry)]
    for walk in walks:
        points = _dedupe([xy_start] + walk)
        if math.dist(points[-1], xy_goal) < 1e-9:
            points = points[:-1]
        turn_from = 1 if inside else 0
        if turn_from >= len(points) - 1 and abs(wrap_angle(goal.theta - start.theta)) > 1e-9:
            continue  # no leg on clean floor to turn on
        candidates.append(with_headings(points, start.theta, goal.theta, turn_from) + [goal])
    best, best_length = None, math.inf
    for poses in candidates:
        poses = [p for i, p in enumerate(poses)
                 if i == 0 or math.hypot(p.x - poses[i - 1].x, p.y - poses[i - 1].y) > 1e-9
                 or abs(wrap_angle(p.theta - poses[i - 1].theta)) > 1e-9]
        if any(math.hypot(b.x - a.x, b.y - a.y) < 1e-9 < abs(wrap_angle(b.theta - a.theta))
               for a, b in zip(poses, poses[1:])):
            continue  # a turn on the spot: not a path to follow
        length = sum(math.hypot(b.x - a.x, b.y - a.y) for a, b in zip(poses, poses[1:]))
        if length < best_length and all(
                leg_is_clear(polygon, a, b, wheels, radius + margin)
                for a, b in zip(poses, poses[1:])):
            best, best_length = poses, length
    if best is None:
        raise SurveyPlanError(f'no route from the start pose ({start.x:.3f}, {start.y:.3f}, '
                              f'{start.theta:.3f}) to the first lane keeps the wheels off '
                              f'the unsurveyed area: start farther from it')
    return best
