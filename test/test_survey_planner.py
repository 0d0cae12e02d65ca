"""
The survey planner: every plan driven kinematically is complete and safe.

Coverage and wheels on unswept floor are checked by the verifier, which shares no code with
the planner; impossible geometries are refused with their reason; lane count and time are
checked against hand derivations.
"""

import math

from hypothesis import assume, event, given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.survey.config import SurveyConfig
from swerve_icr_ros.survey.planner import lane_offsets, plan_survey, SurveyPlanError
from swerve_icr_ros.survey.verifier import verify_survey

PAPER = SwerveGeometry.paper_robot()


def trapezoid(length: float, speed: float, acceleration: float, dt: float):
    """Return times and distances of a rest-to-rest piece: ramp, cruise, ramp."""
    ramp = min(speed / acceleration, math.sqrt(length / acceleration))
    top = acceleration * ramp
    cruise = (length - top * ramp) / top if top > 0 else 0.0
    total = 2.0 * ramp + cruise
    t = np.append(np.arange(0.0, total, dt), total)
    down = np.clip(t - ramp - cruise, 0.0, ramp)
    s = (0.5 * acceleration * np.minimum(t, ramp) ** 2 + top * np.clip(t - ramp, 0.0, cruise)
         + top * down - 0.5 * acceleration * down ** 2)
    return t, np.minimum(s, length)


def drive(segments, acceleration: float, dt: float = 0.01, pause: float = 0.1):
    """
    Drive the segments kinematically: each piece between poses from rest to rest.

    The heading turns the short way in proportion to arc length, as the controller's path
    following does; ``pause`` s at rest after each piece. Return times (N,), poses (N, 3).
    """
    times, poses, now = [], [], 0.0
    for segment in segments:
        for a, b in zip(segment.poses, segment.poses[1:]):
            length = math.hypot(b.x - a.x, b.y - a.y)
            t, s = trapezoid(length, segment.speed, acceleration, dt)
            f = s / length
            turn = math.remainder(b.theta - a.theta, 2.0 * math.pi)
            poses.append(np.column_stack([a.x + f * (b.x - a.x), a.y + f * (b.y - a.y),
                                          a.theta + f * turn]))
            times.append(now + t)
            now += t[-1] + pause
    t = np.concatenate(times)
    keep = np.append(np.diff(t) > 1e-9, True)
    return t[keep], np.vstack(poses)[keep]


def run(config: SurveyConfig, geometry: SwerveGeometry, cell: float = 0.005):
    """Plan, drive and verify; return the plan and the verifier's report."""
    plan = plan_survey(config, geometry)
    t, poses = drive(plan.segments, plan.acceleration)
    report = verify_survey(t, poses, config.footprint, geometry.positions,
                           config.wheel_contact_width, config.area, config.survey_speed,
                           geometry.names, cell_size=cell)
    return plan, report, t


def test_default_plan_covers_the_area_safely_at_the_estimated_time():
    """Default: 2 lanes along +x, full coverage, no violation, time and efficiency as derived."""
    config = SurveyConfig()
    plan, report, t = run(config, PAPER)
    assert report.coverage == 1.0
    assert report.violations == []
    assert plan.heading == 0.0 and plan.lane_direction == (1.0, 0.0)
    # Lanes: span 2 m + 2 * 0.02 m, sensor 1.2 m wide, pitch <= 1.18 m -> 2 lanes.
    assert plan.lane_count == 2
    a, v, vt = 2.0, 0.0508, 0.25  # a = 20 rad/s^2 * 0.1 m
    brake = v * v / (2 * a)
    lead_in = 0.05                                    # at survey speed before the area
    lane = 2.0 + 0.1 + 2 * (0.02 + brake) + lead_in   # sensor wholly before to wholly past
    pitch = (2.04 - 1.2)                              # the two lanes' lateral distance
    start_u, start_v = 1.0 - 0.7 - 0.02 - brake - lead_in, -1.0 - 0.02 + 0.6
    approach = math.hypot(start_u, start_v)
    pieces = [(approach, vt), (lane, v), (lane, vt), (pitch, vt), (lane, v), (lane, vt)]
    expected = sum(length / speed + speed / a for length, speed in pieces) + 5 * 0.5
    assert plan.estimated_time == pytest.approx(expected, rel=1e-9)
    assert plan.efficiency == pytest.approx(4.0 / (1.2 * v) / expected)
    assert plan.efficiency >= 0.45
    # The kinematic run has no arrival time but a 0.1 s pause per piece.
    assert t[-1] == pytest.approx(expected - 5 * 0.5 + 6 * 0.1, abs=0.1)
    survey = [s for s in plan.segments if s.kind == 'survey']
    assert all(s.speed == 0.0508 for s in survey) and len(survey) == 2


def test_lane_offsets_cover_the_grown_span_with_overlap():
    """3 lanes for 2.5 m with a 1.2 m sensor: strips flush with the edges, overlap >= 0.02."""
    offsets, pitch = lane_offsets(0.0, 2.5, -0.6, 0.6, 0.02)
    assert len(offsets) == 1 + math.ceil((2.54 - 1.2) / 1.18) == 3
    strips = [(v - 0.6, v + 0.6) for v in offsets]
    assert strips[0][0] == pytest.approx(-0.02) and strips[-1][1] == pytest.approx(2.52)
    assert all(a[1] - b[0] >= 0.02 - 1e-12 for a, b in zip(strips, strips[1:]))
    assert pitch == pytest.approx((2.54 - 1.2) / 2)
    single, _ = lane_offsets(0.0, 0.5, -0.6, 0.6, 0.02)
    assert single == [pytest.approx(0.25)]


@pytest.mark.parametrize('footprint, reason', [
    ((0.6, -0.3, 0.7, 0.3), 'does not hold the wheel track'),   # narrower than the track
    ((-0.1, -0.7, 0.1, 0.7), 'not ahead of the wheel'),          # between the wheels
    ((0.6, -0.51, 0.7, 0.51), 'does not hold the wheel track'),  # no room for the contact
])
def test_impossible_footprints_are_refused_with_the_reason(footprint, reason):
    """Every driving direction fails: the error says why for each."""
    with pytest.raises(SurveyPlanError, match=reason):
        plan_survey(SurveyConfig(footprint=footprint), PAPER)


def test_start_on_the_area_and_too_fast_transit_are_refused():
    """A wheel on the area at the start, or a transit speed above r * Psi_max."""
    with pytest.raises(SurveyPlanError, match='start pose .* puts wheel'):
        plan_survey(SurveyConfig(start_pose=(0.6, 0.0, 0.0)), PAPER)
    with pytest.raises(SurveyPlanError, match='transit_speed'):
        plan_survey(SurveyConfig(transit_speed=1.5), PAPER)


def test_turning_start_close_to_the_area_turns_only_on_clean_floor():
    """Facing away 0.6 m from the area: the half turn is made out on the ring, safely."""
    config = SurveyConfig(start_pose=(0.4, 0.0, math.pi))
    plan, report, _ = run(config, PAPER, cell=0.01)
    assert report.violations == [] and report.coverage == 1.0
    approach = plan.segments[0]
    assert approach.kind == 'transit' and len(approach.poses) >= 3


def test_bad_config_is_refused_naming_the_parameter():
    """Shapes and ranges are checked at construction."""
    with pytest.raises(ValueError, match='area'):
        SurveyConfig(area=(1.0, 0.0, 0.0, 1.0))
    with pytest.raises(ValueError, match='survey_speed'):
        SurveyConfig(survey_speed=-1.0)
    with pytest.raises(ValueError, match='start_pose'):
        SurveyConfig(start_pose=(0.0, 0.0))
    with pytest.raises(ValueError, match='not convex'):
        SurveyConfig(area=(0.0, 0.0, 2.0, 0.0, 1.0, 0.5, 2.0, 1.0, 0.0, 1.0))
    with pytest.raises(ValueError, match='three or more'):
        SurveyConfig(area=(0.0, 0.0, 1.0, 0.0, 1.0))
    clockwise = SurveyConfig(area=(0.0, 0.0, 0.0, 1.0, 1.0, 0.0)).polygon
    assert clockwise.tolist() == [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]  # turned round


def convex_hull(points):
    """Return the convex hull, counter-clockwise, by Andrew's monotone chain."""
    points = sorted(set(points))

    def half(sequence):
        chain = []
        for p in sequence:
            while len(chain) >= 2 and ((chain[-1][0] - chain[-2][0]) * (p[1] - chain[-2][1])
                                       - (chain[-1][1] - chain[-2][1]) * (p[0] - chain[-2][0])
                                       <= 1e-9):
                chain.pop()
            chain.append(p)
        return chain[:-1]

    return half(points) + half(points[::-1])


def shoelace(points) -> float:
    """Return the area of a polygon."""
    x, y = np.array(points).T
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))


@st.composite
def survey_cases(draw):
    """Draw a robot (3-5 modules), a footprint ahead in a random direction, area and start."""
    n = draw(st.integers(3, 5))
    half = draw(st.floats(0.1, 0.5)), draw(st.floats(0.1, 0.5))
    modules = np.array([[draw(st.floats(-half[0], half[0])), draw(st.floats(-half[1], half[1]))]
                        for _ in range(n)])
    modules[0] = [half[0], half[1]]
    modules[1] = [-half[0], -half[1]]
    geometry = SwerveGeometry(tuple(f'm{i}' for i in range(n)), modules, 0.1, 10.0)
    contact = draw(st.floats(0.0, 0.06))
    # Footprint in a drive frame (+u ahead), then turned into base_link by a quarter turn k.
    # Three in four safe (the front edge and both sides 0.021 m or more beyond the wheels);
    # else one of the three spoilt, to or just past the 0.02 m margin.
    depth, gap = draw(st.floats(0.02, 0.2)), draw(st.floats(0.0, 0.3))
    sides = [draw(st.floats(0.021, 0.2)), draw(st.floats(0.021, 0.2))]
    spoil = draw(st.sampled_from([None, None, None, None, None, None, 'front', 'left', 'right']))
    short = draw(st.floats(-0.1, 0.0199))
    if spoil == 'front':
        gap = short - depth
    elif spoil:
        sides[spoil == 'right'] = short
    over_left, over_right = sides
    k = draw(st.integers(0, 3))
    turn = np.array([[math.cos(k * math.pi / 2), -math.sin(k * math.pi / 2)],
                     [math.sin(k * math.pi / 2), math.cos(k * math.pi / 2)]]).round()
    drive_frame = modules @ turn  # rows R^T p: module positions in the drive frame
    front = drive_frame[:, 0].max() + contact / 2
    box = np.array([[front + gap, drive_frame[:, 1].min() - contact / 2 - over_right],
                    [front + gap + depth, drive_frame[:, 1].max() + contact / 2 + over_left]])
    corners = box @ turn.T
    footprint = (*corners.min(axis=0), *corners.max(axis=0))
    size = draw(st.floats(0.2, 1.2)), draw(st.floats(0.2, 1.2))
    area = (0.0, 0.0, size[0], size[1])
    if draw(st.booleans()):  # a convex polygon inside that box instead
        points = [(draw(st.floats(0.0, size[0])), draw(st.floats(0.0, size[1])))
                  for _ in range(draw(st.integers(3, 7)))]
        hull = convex_hull(points)
        assume(len(hull) >= 3 and shoelace(hull) > 0.02)
        area = tuple(float(c) for p in hull for c in p)
    bearing, distance = draw(st.floats(-math.pi, math.pi)), draw(st.floats(0.3, 2.0))
    centre = np.array([size[0] / 2, size[1] / 2])
    start = centre + (distance + max(size) / 2) * np.array([math.cos(bearing),
                                                            math.sin(bearing)])
    config = SurveyConfig(area=area, footprint=tuple(float(v) for v in footprint),
                          wheel_contact_width=contact, survey_speed=draw(st.floats(0.05, 0.2)),
                          transit_speed=0.4, lane_overlap=draw(st.floats(0.01, 0.05)),
                          start_pose=(float(start[0]), float(start[1]),
                                      draw(st.floats(-3.1, 3.1))))
    return config, geometry


def feasible_somewhere(config: SurveyConfig, geometry: SwerveGeometry) -> bool:
    """Return the test's own safety condition over the four driving directions in base_link."""
    c, m = config.wheel_contact_width / 2, config.wheel_margin
    x0, y0, x1, y1 = config.footprint
    p = geometry.positions
    for ahead, side, f_max, side_lo, side_hi in (
            (p[:, 0], p[:, 1], x1, y0, y1), (-p[:, 0], -p[:, 1], -x0, -y1, -y0),
            (p[:, 1], -p[:, 0], y1, -x1, -x0), (-p[:, 1], p[:, 0], -y0, x0, x1)):
        if (ahead.max() + c + m <= f_max and side_lo + m <= side.min() - c
                and side.max() + c <= side_hi - m):
            return True
    return False


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(survey_cases())
def test_random_plans_cover_the_area_and_never_touch_unswept_floor(case):
    """Any geometry: the plan driven kinematically is complete and safe, or refused rightly."""
    config, geometry = case
    if not feasible_somewhere(config, geometry):
        event('refused: geometry')
        with pytest.raises(SurveyPlanError, match='sensor'):
            plan_survey(config, geometry)
        return
    try:
        plan, report, _ = run(config, geometry, cell=0.01)
    except SurveyPlanError as error:
        # Only a start near the area may be refused: within reach of a wheel at some heading.
        event('refused: start')
        assert 'start' in str(error)
        reach = np.hypot(*geometry.positions.T).max() + config.wheel_contact_width / 2
        start = config.start
        (x0, y0), (x1, y1) = np.min(config.polygon, axis=0), np.max(config.polygon, axis=0)
        gap = math.hypot(max(x0 - start.x, 0, start.x - x1), max(y0 - start.y, 0, start.y - y1))
        assert gap < reach + config.wheel_margin
        return
    event('planned')
    assert report.violations == [], report.violations[:3]
    assert report.coverage == 1.0
    assert all(s.speed == config.survey_speed for s in plan.segments if s.kind == 'survey')


def test_a_slanted_rectangle_is_surveyed_along_its_own_edges():
    """A 2 m x 1 m area turned by 30 deg: lanes along its long edge, complete and safe."""
    c, s = math.cos(math.pi / 6), math.sin(math.pi / 6)
    corners = [(1.5 + c * u - s * v, 0.5 + s * u + c * v)
               for u, v in ((0, 0), (2, 0), (2, 1), (0, 1))]
    config = SurveyConfig(area=tuple(x for p in corners for x in p))
    plan, report, _ = run(config, PAPER, cell=0.01)
    assert report.coverage == 1.0 and report.violations == []
    # Along the long edge one lane (1 m + 0.04 m fits in the 1.2 m strip) is the fastest.
    assert plan.lane_count == 1
    assert abs(plan.lane_direction[0] * c + plan.lane_direction[1] * s) == pytest.approx(1.0)
    assert plan.area_size == pytest.approx(2.0)
