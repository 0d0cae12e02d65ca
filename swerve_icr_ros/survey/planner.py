"""
The comb survey plan: lanes driven sensor-first, left again over the floor they surveyed.

The robot keeps one heading for the whole survey and only translates (a swerve robot can).
In the *drive frame* (base_link turned so the driving direction is +u, lateral +v) the
sensor spans [f_min, f_max] x [l_min, l_max] and wheel i sits at (a_i, b_i) with a contact
disc of radius c. A lane is driven at survey speed in +u from where the sensor is wholly
before the area to where it is wholly past it; then the robot drives back along the same
lane at transit speed, steps sideways off the area to the next lane, and so on.

Why it is safe, given l_min + margin <= b_i - c, b_i + c <= l_max - margin (the sensor
strip holds every wheel track) and a_i + c + margin <= f_max (every wheel behind the
sensor's front edge): on a lane every wheel rolls inside the lane's strip and behind the
front edge, i.e. on floor the sensor swept earlier; the return runs in the same strip over
floor swept on the way in; the lane start is ``lane_overlap`` + the braking distance +
``lead_in`` before the area (the start transient settles before the sensor reaches it), so
the sideways steps run off the area. Before the first lane the robot keeps to
clean floor (:mod:`transit`), turning only where no wheel can reach the area.

Time: each straight piece with the controller stopping at its ends takes l/v + v/a
(trapezoid; 2 sqrt(l/a) when too short to reach v), a = r * max wheel acceleration, plus
``arrival_time`` per segment. Efficiency = area / (sensor width x survey speed) / time.
"""

from dataclasses import dataclass
import math

import numpy as np

from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.se2 import Pose2D, rotation, wrap_angle
from swerve_icr_ros.motion.config import MotionConfig
from swerve_icr_ros.survey.config import area_polygon, SurveyConfig
from swerve_icr_ros.survey.transit import leg_is_clear, route_outside, SurveyPlanError

__all__ = ['plan_survey', 'Segment', 'SurveyPlan', 'SurveyPlanError', 'piece_time']

SURVEY, TRANSIT = 'survey', 'transit'

#: base_link driving directions tried: +x, +y, -x, -y (angle of the direction in base_link).
DRIVE_ANGLES = (0.0, math.pi / 2.0, math.pi, -math.pi / 2.0)


@dataclass(frozen=True)
class Segment:
    """One path for the controller: poses (odom) followed in order at ``speed``."""

    poses: tuple
    speed: float
    kind: str
    label: str

    @property
    def length(self) -> float:
        """Return the length of the polyline through the poses (m)."""
        return sum(math.hypot(b.x - a.x, b.y - a.y) for a, b in zip(self.poses, self.poses[1:]))

    def duration(self, acceleration: float, arrival_time: float = 0.0) -> float:
        """Return the time to drive it, stopping at every pose, plus ``arrival_time``."""
        return arrival_time + sum(
            piece_time(math.hypot(b.x - a.x, b.y - a.y), self.speed, acceleration)
            for a, b in zip(self.poses, self.poses[1:]))


def piece_time(length: float, speed: float, acceleration: float) -> float:
    """
    Return the time of a straight piece from rest to rest: l/v + v/a, or 2 sqrt(l/a).

    The second form is the triangle profile of a piece shorter than v^2/a.
    """
    if length >= speed * speed / acceleration:
        return length / speed + speed / acceleration
    return 2.0 * math.sqrt(length / acceleration)


@dataclass(frozen=True)
class SurveyPlan:
    """The segments in order, the pattern chosen and the time estimate."""

    segments: tuple
    heading: float
    lane_direction: tuple
    lane_count: int
    lane_pitch: float
    sensor_width: float
    area: tuple
    survey_speed: float
    acceleration: float
    estimated_time: float

    @property
    def area_size(self) -> float:
        """Return the surveyed area (m^2), by the shoelace formula."""
        x, y = area_polygon(self.area).T
        return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))

    @property
    def efficiency(self) -> float:
        """Return area / (sensor width x survey speed) / estimated time."""
        return self.area_size / (self.sensor_width * self.survey_speed) / self.estimated_time


def drive_frame(footprint, positions: np.ndarray, drive_angle: float) -> tuple:
    """Return the footprint (f_min, l_min, f_max, l_max) and wheels (n, 2) in the drive frame."""
    turn = rotation(-drive_angle)
    x0, y0, x1, y1 = footprint
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]) @ turn.T
    box = (*corners.min(axis=0), *corners.max(axis=0))
    return tuple(float(v) for v in (box[0], box[1], box[2], box[3])), positions @ turn.T


def geometry_problem(box, wheels: np.ndarray, radius: float, margin: float):
    """Return why this driving direction cannot survey safely, or None if it can."""
    f_min, l_min, f_max, l_max = box
    track = (float(wheels[:, 1].min()) - radius, float(wheels[:, 1].max()) + radius)
    if l_min + margin > track[0] or track[1] > l_max - margin:
        return (f'the sensor strip [{l_min:.3f}, {l_max:.3f}] m does not hold the wheel '
                f'track [{track[0]:.3f}, {track[1]:.3f}] m with {margin} m to spare')
    front = float(wheels[:, 0].max()) + radius
    if front + margin > f_max:
        return (f'the sensor front edge at {f_max:.3f} m is not ahead of the wheel '
                f'contact at {front:.3f} m by {margin} m')
    return None


def lane_offsets(low: float, high: float, l_min: float, l_max: float, overlap: float):
    """
    Return the lateral positions v_k of base_link that sweep [low - o, high + o].

    N = 1 + ceil((S - w) / (w - o)) lanes for span S = high - low + 2 o and sensor width
    w, evenly spaced (pitch <= w - o), the outer strips flush with the grown edges.
    """
    width, span = l_max - l_min, high - low + 2.0 * overlap
    if span <= width:
        return [0.5 * (low + high) - 0.5 * (l_min + l_max)], 0.0
    count = 1 + int(math.ceil((span - width) / (width - overlap) - 1e-12))
    pitch = (span - width) / (count - 1)
    return [low - overlap - l_min + k * pitch for k in range(count)], pitch


def band_extent(u: np.ndarray, v: np.ndarray, low: float, high: float):
    """
    Return (min, max) of u over a convex polygon (vertices u, v) cut to low <= v <= high.

    The extremes lie at vertices inside the band or where edges cross its two lines.
    """
    values = list(u[(v >= low) & (v <= high)])
    for (ua, va), (ub, vb) in zip(zip(u, v), zip(np.roll(u, -1), np.roll(v, -1))):
        for level in (low, high):
            if (va - level) * (vb - level) < 0.0:
                values.append(ua + (level - va) / (vb - va) * (ub - ua))
    return (min(values), max(values)) if values else None


def _comb(config: SurveyConfig, positions, lane_angle: float, drive_angle: float,
          reverse: bool, acceleration: float):
    """Return the comb plan for one lane direction (odom) and driving direction (base_link)."""
    radius, margin = 0.5 * config.wheel_contact_width, config.wheel_margin
    box, wheels = drive_frame(config.footprint, positions, drive_angle)
    problem = geometry_problem(box, wheels, radius, margin)
    if problem:
        raise SurveyPlanError(problem)
    f_min, l_min, f_max, l_max = box
    e_u = np.array([math.cos(lane_angle), math.sin(lane_angle)])
    e_v = np.array([-e_u[1], e_u[0]])
    polygon = config.polygon
    u, v = polygon @ e_u, polygon @ e_v
    brake = config.survey_speed ** 2 / (2.0 * acceleration)
    run = config.lane_overlap + brake
    offsets, pitch = lane_offsets(float(v.min()), float(v.max()), l_min, l_max,
                                  config.lane_overlap)
    if reverse:
        offsets = offsets[::-1]
    # Per lane: from the sensor wholly before the area's part in its strip to wholly past.
    extents = [band_extent(u, v, lateral + l_min, lateral + l_max) for lateral in offsets]
    starts = [low - f_max - run - config.lead_in for low, _ in extents]
    ends = [high - f_min + run for _, high in extents]
    heading = float(wrap_angle(lane_angle - drive_angle))

    def pose(u, v):
        x, y = u * e_u + v * e_v
        return Pose2D(float(x), float(y), heading)

    segments = []
    approach = route_outside(polygon, config.start, pose(starts[0], offsets[0]),
                             positions, radius, margin, tuple(e_u))
    if len(approach) > 1:
        segments.append(Segment(tuple(approach), config.transit_speed, TRANSIT, 'approach'))
    for k, lateral in enumerate(offsets):
        segments.append(Segment((pose(starts[k], lateral), pose(ends[k], lateral)),
                                config.survey_speed, SURVEY, f'lane {k + 1}'))
        back = [(ends[k], lateral), (starts[k], lateral)]
        if k + 1 < len(offsets):
            # Step sideways where both lanes start off the area: the nearer start line.
            step = min(starts[k], starts[k + 1])
            back += [(step, lateral), (step, offsets[k + 1]), (starts[k + 1], offsets[k + 1])]
        back = [pose(*p) for i, p in enumerate(back) if i == 0 or math.dist(p, back[i - 1]) > 1e-9]
        if not all(leg_is_clear(polygon, a, b, positions, radius + margin)
                   for a, b in zip(back[1:], back[2:])):
            raise SurveyPlanError('a sideways step between lanes would touch the area')
        segments.append(Segment(tuple(back), config.transit_speed, TRANSIT, f'return {k + 1}'))
    total = sum(s.duration(acceleration, config.arrival_time) for s in segments)
    return SurveyPlan(tuple(segments), heading, tuple(float(v) for v in e_u), len(offsets),
                      pitch, l_max - l_min, tuple(config.area), config.survey_speed,
                      acceleration, total)


def plan_survey(config: SurveyConfig, geometry: SwerveGeometry,
                max_wheel_acceleration: float = MotionConfig().max_wheel_acceleration
                ) -> SurveyPlan:
    """
    Return the fastest safe comb plan over lane directions, driving directions and order.

    Lanes run along odom +-x or +-y, or along or across any edge of the area; the driving
    direction is base_link +-x or +-y, one that the footprint is ahead of; the ground
    acceleration is r * max_wheel_acceleration. Raise :class:`SurveyPlanError` naming the
    reason when no combination is safe.
    """
    acceleration = geometry.wheel_radius * max_wheel_acceleration
    if config.transit_speed > geometry.max_ground_speed:
        raise SurveyPlanError(f'transit_speed {config.transit_speed} m/s is above the '
                              f'top ground speed of the wheels, {geometry.max_ground_speed} m/s')
    plans, reasons = [], []
    edges = np.diff(np.vstack([config.polygon, config.polygon[:1]]), axis=0)
    lane_angles = {}  # one of each direction, rounded only to find the repeats
    for edge_angle in [0.0, *np.arctan2(edges[:, 1], edges[:, 0])]:
        for quarter in DRIVE_ANGLES:
            angle = float(wrap_angle(edge_angle + quarter))
            lane_angles.setdefault(round(angle, 9), angle)
    for drive_angle, name in zip(DRIVE_ANGLES, ('+x', '+y', '-x', '-y')):
        for lane_angle in lane_angles.values():
            for reverse in (False, True):
                try:
                    plans.append(_comb(config, geometry.positions, lane_angle, drive_angle,
                                       reverse, acceleration))
                except SurveyPlanError as error:
                    reasons.append(f'driving base_link {name}: {error}')
    if not plans:
        raise SurveyPlanError('no safe survey plan: ' + '; '.join(dict.fromkeys(reasons)))
    return min(plans, key=lambda plan: plan.estimated_time)
