"""Tests of the RViz markers: what each marker is, where it is, and that it can disappear."""

import math

import pytest
from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.nodes.markers import controller_markers, footprint_outline
from visualization_msgs.msg import Marker

GEOMETRY = SwerveGeometry.paper_robot()


def build(**data):
    """Return the markers for the paper's robot, all wheels at 0.3 rad and 5 rad/s."""
    args = {'steer_angles': [0.3] * 4, 'drive_speeds': [5.0, 5.0, -5.0, 0.0]}
    args.update(data)
    return controller_markers(GEOMETRY, stamp_of(12), 'base_link', 'odom', **args).markers


def stamp_of(sec):
    """Return a builtin_interfaces/Time."""
    from builtin_interfaces.msg import Time
    return Time(sec=sec)


def by_ns(markers) -> dict:
    """Return {(ns, id): marker}."""
    return {(m.ns, m.id): m for m in markers}


def test_everything_shown_with_an_icr_a_goal_and_a_path():
    """4 + n markers, unique (ns, id), each of its type, in its frame, stamped."""
    markers = build(icr=(2.0, -1.0), goal=(1.0, 1.0, 1.0), path=[(0, 0), (0.5, 0.5), (1, 1)])
    found = by_ns(markers)
    assert len(markers) == len(found) == 4 + 4
    assert all(m.action == Marker.ADD and m.header.stamp.sec == 12 for m in markers)
    kinds = {key: (m.type, m.header.frame_id) for key, m in found.items()}
    assert kinds == {('footprint', 0): (Marker.LINE_STRIP, 'base_link'),
                     ('modules', 0): (Marker.ARROW, 'base_link'),
                     ('modules', 1): (Marker.ARROW, 'base_link'),
                     ('modules', 2): (Marker.ARROW, 'base_link'),
                     ('modules', 3): (Marker.ARROW, 'base_link'),
                     ('icr', 0): (Marker.SPHERE, 'odom'),
                     ('goal', 0): (Marker.ARROW, 'odom'),
                     ('path', 0): (Marker.LINE_STRIP, 'odom')}
    icr = found['icr', 0].pose.position
    assert (icr.x, icr.y) == (2.0, -1.0)
    path = found['path', 0].points
    assert [(p.x, p.y) for p in path] == [(0, 0), (0.5, 0.5), (1, 1)]


def test_module_arrows_along_the_command_scaled_by_speed():
    """Arrow i: from p_i, 0.5 s * r * psi_i along phi_i; the master in its own colour."""
    found = by_ns(build())
    speeds = [5.0, 5.0, -5.0, 0.0]
    for i, (a, b) in enumerate(GEOMETRY.positions):
        start, end = found['modules', i].points
        assert (start.x, start.y) == pytest.approx((a, b))
        length = 0.5 * 0.1 * speeds[i]   # 0.25 m, 0.25 m, 0.25 m backwards, 0
        assert (end.x, end.y) == pytest.approx((a + length * math.cos(0.3),
                                                b + length * math.sin(0.3)))
    colours = [tuple(getattr(found['modules', i].color, c) for c in 'rgba') for i in range(4)]
    assert colours[0] != colours[1] and len(set(colours[1:])) == 1   # master rear_left


def test_goal_arrow_points_along_its_yaw():
    """The goal's pose is (x, y) with the quaternion of a turn by yaw about z."""
    goal = by_ns(build(goal=(1.0, -2.0, -2.5)))['goal', 0]
    assert (goal.pose.position.x, goal.pose.position.y) == (1.0, -2.0)
    q = goal.pose.orientation
    assert (q.x, q.y, q.z, q.w) == pytest.approx((0.0, 0.0, math.sin(-1.25), math.cos(-1.25)))


def test_what_is_gone_is_deleted():
    """No ICR (translation), no goal, a path of one point: each is an explicit DELETE."""
    markers = build(icr=None, goal=None, path=[(1.0, 1.0)])
    found = by_ns(markers)
    assert len(markers) == 8
    for key in (('icr', 0), ('goal', 0), ('path', 0)):
        assert found[key].action == Marker.DELETE
        assert found[key].header.frame_id == 'odom'
    assert found['footprint', 0].action == Marker.ADD


def test_footprint_is_the_square_grown_by_a_wheel_radius():
    """The paper's 1 m square with r = 0.1 m gives the 1.2 m square, closed."""
    found = by_ns(build())
    points = [(p.x, p.y) for p in found['footprint', 0].points]
    assert points[0] == points[-1]
    corners = sorted({(round(x, 12), round(y, 12)) for x, y in points})
    assert corners == [(-0.6, -0.6), (-0.6, 0.6), (0.6, -0.6), (0.6, 0.6)]
    assert len(points) == 5
    assert found['footprint', 0].scale.x > 0.0


def test_footprint_of_a_triangle_is_convex_and_contains_every_module():
    """Three modules: the hull winds counter-clockwise and every module is inside it."""
    positions = [(0.4, 0.0), (-0.3, 0.35), (-0.3, -0.35)]
    hull = footprint_outline(positions, 0.05)
    edges = list(zip(hull[:-1], hull[1:]))
    for (x0, y0), (x1, y1) in edges:
        for a, b in positions:   # left of every counter-clockwise edge, by the margin
            cross = (x1 - x0) * (b - y0) - (y1 - y0) * (a - x0)
            assert cross / math.hypot(x1 - x0, y1 - y0) >= 0.05 - 1e-12
    assert len(hull) - 1 == 6   # 3 x 4 corners, of which the hull keeps six
