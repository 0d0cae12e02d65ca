"""
The ``survey`` parameters: floor area, sensor footprint, wheel contact, speeds, start pose.

Defaults suit the paper's 1 m robot (modules at (+-0.5, +-0.5) m) on a 2 m x 2 m floor area
1 m ahead of the origin, where the simulated robot starts.

The default sensor is a bar 1.2 m wide and 0.1 m deep, 0.08 m ahead of the front wheels'
contact patches (base_link x from 0.6 to 0.7 m, y from -0.6 to 0.6 m): about the active
area of two large alpha floor-monitor probes side by side (~0.1 m x 0.6 m each), carried
1/4 inch above the floor in front of the frame. It spans 0.08 m beyond the outer edge of
each wheel track (wheel contact at |y| <= 0.5 + 0.02 m), so that while it is driven forward
every wheel rolls inside the strip it has just swept, with room for tracking error.
"""

from dataclasses import dataclass
import math

import numpy as np

from swerve_icr_ros.core.parameters import check_ranges, parameter
from swerve_icr_ros.core.se2 import Pose2D
from swerve_icr_ros.motion.config import SURVEY_PATH_SPEED

#: 2 in/s, the paper's survey speed (section 2): the one value, kept with the path speed.
SURVEY_SPEED = SURVEY_PATH_SPEED


@dataclass(frozen=True)
class SurveyConfig:
    """
    What to survey and how: every field is a parameter of the ``survey`` section.

    Rectangles are [x_min, y_min, x_max, y_max]: the area in the odometry frame, the sensor
    footprint in base_link. The area may instead be a convex polygon, its vertices flat as
    [x1, y1, x2, y2, x3, y3, ...] (three or more, either turning sense). Floor outside the
    area is taken as clean.
    """

    area: tuple = parameter([1.0, -1.0, 3.0, 1.0], 'floor area to survey in the odometry '
                            'frame: [x_min, y_min, x_max, y_max], or a convex polygon '
                            '[x1, y1, x2, y2, x3, y3, ...]', unit='m', low=-1e4, high=1e4)
    footprint: tuple = parameter([0.6, -0.6, 0.7, 0.6], 'sensor footprint, [x_min, y_min, '
                                 'x_max, y_max] in base_link', unit='m', low=-10.0, high=10.0)
    wheel_contact_width: float = parameter(0.04, 'diameter of the disc that holds a wheel '
                                           'contact patch at any steer angle', unit='m',
                                           low=0.0, high=1.0)
    survey_speed: float = parameter(SURVEY_SPEED, 'speed of the sensor over the area while '
                                    'surveying (2 in/s)', unit='m/s', low=1e-3, high=5.0)
    transit_speed: float = parameter(0.25, 'speed of moves that survey nothing', unit='m/s',
                                     low=1e-3, high=5.0)
    start_pose: tuple = parameter([0.0, 0.0, 0.0], 'start pose [x, y, yaw] in the odometry '
                                  'frame, outside the area on clean floor', unit='m, m, rad',
                                  low=-1e4, high=1e4)
    lane_overlap: float = parameter(0.02, 'overlap of neighbouring lanes, and how far the '
                                    'sensor sweeps beyond each edge of the area', unit='m',
                                    low=0.005, high=1.0)
    lead_in: float = parameter(0.05, 'distance each lane is driven at survey speed before '
                               'the sensor reaches the area, for the start to settle',
                               unit='m', low=0.0, high=1.0)
    wheel_margin: float = parameter(0.02, 'least distance from a wheel contact to the edges '
                                    'of the swept strip and to the area before it is swept',
                                    unit='m', low=0.0, high=1.0)
    arrival_time: float = parameter(0.5, 'time allowed per segment for the controller to '
                                    'settle at its last pose, in the time estimate', unit='s',
                                    low=0.0, high=60.0)
    cell_size: float = parameter(0.005, 'raster cell of the verifier', unit='m', low=1e-4,
                                 high=0.1)
    speed_tolerance: float = parameter(0.05, 'relative band around survey_speed in which a '
                                       'sweep counts', low=0.0, high=0.5)
    speed_window: float = parameter(0.1, 'time over which the verifier measures the sensor '
                                    'speed (0 = between consecutive poses)', unit='s',
                                    low=0.0, high=5.0)

    def __post_init__(self):
        """Check ranges and shapes, naming the parameter."""
        check_ranges(self)
        box = self.footprint
        if len(box) != 4 or not (box[0] < box[2] and box[1] < box[3]):
            raise ValueError(f'parameter footprint must be [x_min, y_min, x_max, y_max] '
                             f'with x_min < x_max and y_min < y_max, got {list(box)}')
        if len(self.area) == 4:
            if not (self.area[0] < self.area[2] and self.area[1] < self.area[3]):
                raise ValueError(f'parameter area must be [x_min, y_min, x_max, y_max] with '
                                 f'x_min < x_max and y_min < y_max, got {list(self.area)}')
        else:
            convex_polygon_problem = _polygon_problem(self.area)
            if convex_polygon_problem:
                raise ValueError(f'parameter area {list(self.area)}: {convex_polygon_problem}')
        if len(self.start_pose) != 3:
            raise ValueError(f'parameter start_pose must be [x, y, yaw], got '
                             f'{list(self.start_pose)}')
        if abs(self.start_pose[2]) > math.pi:
            raise ValueError(f'parameter start_pose yaw must be in [-pi, pi], got '
                             f'{self.start_pose[2]}')

    @property
    def polygon(self) -> np.ndarray:
        """Return the area's vertices, (k, 2), counter-clockwise (a rectangle has four)."""
        return area_polygon(self.area)

    @property
    def start(self) -> Pose2D:
        """Return the start pose."""
        return Pose2D(*(float(v) for v in self.start_pose))


def area_polygon(area) -> np.ndarray:
    """
    Return the vertices (k, 2), counter-clockwise, of an ``area`` parameter value.

    Four numbers are a rectangle [x_min, y_min, x_max, y_max]; six or more are vertices.
    """
    values = np.asarray(area, float)
    if len(values) == 4:
        x0, y0, x1, y1 = values
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    points = values.reshape(-1, 2)
    return points if _twice_signed_area(points) > 0 else points[::-1].copy()


def _twice_signed_area(points: np.ndarray) -> float:
    """Return twice the signed area (shoelace): > 0 for counter-clockwise vertices."""
    x, y = points[:, 0], points[:, 1]
    return float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _polygon_problem(area):
    """Return why flat vertices are not a convex polygon, or None."""
    if len(area) % 2 or len(area) < 6:
        return 'need [x_min, y_min, x_max, y_max] or three or more x, y vertices'
    points = np.asarray(area, float).reshape(-1, 2)
    if abs(_twice_signed_area(points)) < 1e-9:
        return 'the polygon has no area'
    edges = np.roll(points, -1, axis=0) - points
    turns = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
    if np.any(np.hypot(edges[:, 0], edges[:, 1]) < 1e-9):
        return 'two vertices coincide'
    if not (np.all(turns >= -1e-12) or np.all(turns <= 1e-12)):
        return 'the polygon is not convex'
    return None
