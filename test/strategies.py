"""Hypothesis strategies shared by the core-library tests: random robots, poses and goals."""

import math

from hypothesis import strategies as st
import numpy as np

from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.se2 import Pose2D

#: An angle in (-pi, pi].
angles = st.floats(-math.pi, math.pi, allow_nan=False).map(
    lambda a: math.pi if a == -math.pi else a)


@st.composite
def geometries(draw, min_modules=2, max_modules=8):
    """
    Draw a swerve robot: 2..8 modules anywhere within 1 m, a random master.

    The second module is placed at least 0.1 m from the first, so that the robot's twist is
    observable from its wheels (the only placement the library rejects).
    """
    n = draw(st.integers(min_modules, max_modules))
    coordinate = st.floats(-1.0, 1.0, allow_nan=False)
    points = [np.array([draw(coordinate), draw(coordinate)])]
    direction = draw(angles)
    distance = draw(st.floats(0.1, 1.0))
    points.append(points[0] + distance * np.array([math.cos(direction), math.sin(direction)]))
    points.extend(np.array([draw(coordinate), draw(coordinate)]) for _ in range(n - 2))
    order = draw(st.permutations(range(n)))
    positions = np.array([points[k] for k in order])
    return SwerveGeometry(tuple(f'm{i}' for i in range(n)), positions,
                          wheel_radius=draw(st.floats(0.03, 0.2)),
                          max_wheel_speed=draw(st.floats(2.0, 50.0)),
                          master=draw(st.integers(0, n - 1)))


@st.composite
def poses(draw, extent=5.0):
    """Draw a pose within ``extent`` m of the origin, any heading."""
    coordinate = st.floats(-extent, extent, allow_nan=False)
    return Pose2D(draw(coordinate), draw(coordinate), draw(angles))


@st.composite
def twists(draw, speed=2.0, turn_rate=3.0, min_turn_rate=0.0):
    """Draw a twist (x_dot, y_dot, omega); |omega| >= ``min_turn_rate`` when that is > 0."""
    linear = st.floats(-speed, speed, allow_nan=False)
    magnitude = draw(st.floats(min_turn_rate, turn_rate))
    sign = draw(st.sampled_from([-1.0, 1.0]))
    return np.array([draw(linear), draw(linear), sign * magnitude])
