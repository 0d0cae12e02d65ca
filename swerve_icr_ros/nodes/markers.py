"""
RViz markers of the controller's state (visualization_msgs/MarkerArray), from plain data.

No node here: the controller calls :func:`controller_markers` at a modest rate and publishes
the result on ``~/markers``. Every marker has a namespace and id of its own
(:data:`NAMESPACES`, id = module index for the modules, else 0), so each new array replaces
the last one in place. Markers that can disappear (the ICR while the robot only translates,
the goal and the path once there is none) are sent with action DELETE instead, so RViz never
shows a stale one.

Frames: the footprint and the module arrows are drawn in the base frame, the ICR, goal and
path in the odometry frame. Lifetimes are 0 (until replaced).
"""

import math
from typing import Optional, Sequence

from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
# swerve_icr_ros sorts before visualization_msgs (the lint's import order is alphabetical).
from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.se2 import quaternion_from_yaw
from visualization_msgs.msg import Marker, MarkerArray

#: Namespace of each kind of marker.
NAMESPACES = ('footprint', 'modules', 'icr', 'goal', 'path')

#: RGBA of each kind of marker; the master module's arrow is coloured apart.
COLOURS = {
    'footprint': (0.2, 0.6, 1.0, 1.0),
    'master': (1.0, 0.5, 0.0, 1.0),
    'slave': (0.2, 0.8, 0.2, 1.0),
    'icr': (1.0, 0.1, 0.1, 0.9),
    'goal': (0.9, 0.1, 0.9, 0.9),
    'path': (1.0, 1.0, 0.2, 0.8),
}


def _marker(ns: str, marker_id: int, marker_type: int, frame_id: str, stamp,
            colour: str) -> Marker:
    """Return an ADD marker with its header, identity, colour and identity orientation."""
    marker = Marker(ns=ns, id=marker_id, type=marker_type, action=Marker.ADD)
    marker.header.frame_id = frame_id
    marker.header.stamp = stamp
    marker.pose.orientation.w = 1.0
    marker.color = ColorRGBA(**dict(zip('rgba', COLOURS[colour])))
    return marker


def deletion(ns: str, marker_id: int, frame_id: str, stamp) -> Marker:
    """Return the DELETE of marker (``ns``, ``marker_id``)."""
    marker = Marker(ns=ns, id=marker_id, action=Marker.DELETE)
    marker.header.frame_id = frame_id
    marker.header.stamp = stamp
    return marker


def _point(x: float, y: float, z: float = 0.0) -> Point:
    """Return a geometry_msgs/Point."""
    return Point(x=float(x), y=float(y), z=float(z))


def footprint_outline(positions, margin: float) -> list:
    """
    Return the convex hull (counter-clockwise, closed) around every module, ``margin`` wide.

    The hull is taken over the corners of a square of half-side ``margin`` around each
    module position, so a rectangular robot gets its rectangle grown by ``margin``.
    """
    corners = sorted({(float(a) + sx * margin, float(b) + sy * margin)
                      for a, b in positions for sx in (-1, 1) for sy in (-1, 1)})

    def cross(o, p, q):
        return (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])

    def half(points):   # Andrew's monotone chain
        chain = []
        for p in points:
            while len(chain) >= 2 and cross(chain[-2], chain[-1], p) <= 0.0:
                chain.pop()
            chain.append(p)
        return chain
    lower, upper = half(corners), half(reversed(corners))
    hull = lower[:-1] + upper[:-1]
    return hull + hull[:1]


def footprint_marker(geometry: SwerveGeometry, base_frame: str, stamp,
                     line_width: float = 0.02) -> Marker:
    """Return the footprint: a closed LINE_STRIP around the modules, a wheel radius out."""
    marker = _marker('footprint', 0, Marker.LINE_STRIP, base_frame, stamp, 'footprint')
    marker.scale.x = line_width
    marker.points = [_point(x, y) for x, y in footprint_outline(geometry.positions,
                                                                geometry.wheel_radius)]
    return marker


def module_markers(geometry: SwerveGeometry, base_frame: str, stamp,
                   steer_angles: Sequence[float], drive_speeds: Sequence[float],
                   seconds: float = 0.5) -> list:
    """
    Return one ARROW per module along its commanded ground velocity (base frame).

    Module i's arrow starts at p_i and ends at p_i + seconds * r * psi_i * (cos phi_i,
    sin phi_i): where the wheel would be after ``seconds`` at the commanded signed drive
    speed psi_i along the steer angle phi_i (eq. 11-12 read backwards). A wheel at rest
    gets a zero-length arrow. The master's arrow has its own colour.
    """
    r = geometry.wheel_radius
    arrows = []
    for i in range(geometry.module_count):
        a, b = geometry.positions[i]
        length = seconds * r * float(drive_speeds[i])
        phi = float(steer_angles[i])
        marker = _marker('modules', i, Marker.ARROW, base_frame, stamp,
                         'master' if i == geometry.master else 'slave')
        marker.points = [_point(a, b), _point(a + length * math.cos(phi),
                                              b + length * math.sin(phi))]
        marker.scale.x, marker.scale.y, marker.scale.z = 0.02, 0.05, 0.05
        arrows.append(marker)
    return arrows


def icr_marker(icr: Optional[Sequence[float]], odom_frame: str, stamp,
               diameter: float = 0.08) -> Marker:
    """Return the ICR as a SPHERE at (x, y) in the odometry frame, or its DELETE if None."""
    if icr is None:
        return deletion('icr', 0, odom_frame, stamp)
    marker = _marker('icr', 0, Marker.SPHERE, odom_frame, stamp, 'icr')
    marker.pose.position = _point(icr[0], icr[1])
    marker.scale.x = marker.scale.y = marker.scale.z = diameter
    return marker


def goal_marker(goal: Optional[Sequence[float]], odom_frame: str, stamp,
                length: float = 0.3) -> Marker:
    """Return the goal (x, y, yaw) as an ARROW pointing along yaw, or its DELETE if None."""
    if goal is None:
        return deletion('goal', 0, odom_frame, stamp)
    marker = _marker('goal', 0, Marker.ARROW, odom_frame, stamp, 'goal')
    marker.pose.position = _point(goal[0], goal[1])
    q = quaternion_from_yaw(float(goal[2]))
    marker.pose.orientation.x, marker.pose.orientation.y = q[0], q[1]
    marker.pose.orientation.z, marker.pose.orientation.w = q[2], q[3]
    marker.scale.x, marker.scale.y, marker.scale.z = length, 0.05, 0.05
    return marker


def path_marker(path: Optional[Sequence[Sequence[float]]], odom_frame: str, stamp,
                line_width: float = 0.015) -> Marker:
    """
    Return the reference or path being followed as a LINE_STRIP through its (x, y, ...).

    With no path, or fewer than two points (RViz draws no strip of one point), its DELETE.
    """
    if path is None or len(path) < 2:
        return deletion('path', 0, odom_frame, stamp)
    marker = _marker('path', 0, Marker.LINE_STRIP, odom_frame, stamp, 'path')
    marker.scale.x = line_width
    marker.points = [_point(p[0], p[1]) for p in path]
    return marker


def controller_markers(geometry: SwerveGeometry, stamp, base_frame: str, odom_frame: str,
                       steer_angles: Sequence[float], drive_speeds: Sequence[float],
                       icr: Optional[Sequence[float]] = None,
                       goal: Optional[Sequence[float]] = None,
                       path: Optional[Sequence[Sequence[float]]] = None) -> MarkerArray:
    """
    Return the whole MarkerArray: footprint, module arrows, ICR, goal and path.

    ``steer_angles`` (rad, base frame) and ``drive_speeds`` (signed wheel rad/s) are the
    commands just sent; ``icr`` is (x, y) in the odometry frame or None while the robot
    translates (eq. 1); ``goal`` is (x, y, yaw) or None; ``path`` a sequence of (x, y, ...)
    or None. Always 4 + n markers, in :data:`NAMESPACES` order.
    """
    markers = [footprint_marker(geometry, base_frame, stamp)]
    markers += module_markers(geometry, base_frame, stamp, steer_angles, drive_speeds)
    markers += [icr_marker(icr, odom_frame, stamp), goal_marker(goal, odom_frame, stamp),
                path_marker(path, odom_frame, stamp)]
    return MarkerArray(markers=markers)
