"""
The survey verifier against hand-made runs with known coverage holes and known violations.

Robot: footprint x 0.3..0.4, y -0.5..0.5 (base_link), wheels at (+-0.2, +-0.2), contact
0.02 m wide; the expected holes, wheels and times are derived here by hand.
"""

import json
import math

import numpy as np
import pytest

from swerve_icr_ros.survey.verifier import verify_survey

V = 0.0508
FOOTPRINT = (0.3, -0.5, 0.4, 0.5)
NAMES = ('front_left', 'rear_left', 'rear_right', 'front_right')
WHEELS = np.array([[0.2, 0.2], [-0.2, 0.2], [-0.2, -0.2], [0.2, -0.2]])
CONTACT = 0.02


def straight(points, speeds, step=0.0005, t0=0.0):
    """
    Return times and poses through ``points`` (x, y) at heading 0, each leg at its speed.

    Samples every ``step`` m; the time of each leg is its length over its speed exactly.
    """
    times, poses = [np.array([t0])], [np.array([[*points[0], 0.0]])]
    for a, b, v in zip(points, points[1:], speeds):
        length = math.dist(a, b)
        s = np.linspace(0.0, 1.0, max(2, int(round(length / step)) + 1))[1:]
        poses.append(np.column_stack([a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]),
                                      np.zeros_like(s)]))
        times.append(times[-1][-1] + s * length / v)
    return np.concatenate(times), np.vstack(poses)


def verify(t, poses, area, **options):
    """Run the verifier with this file's robot."""
    return verify_survey(t, poses, FOOTPRINT, WHEELS, CONTACT, area, V, NAMES, **options)


def test_a_clean_lane_covers_everything_without_violation():
    """Sensor-first at survey speed from before the area to past it: 100 %, no violation."""
    t, poses = straight([(-0.45, 0.0), (0.72, 0.0)], [V])
    report = verify(t, poses, (0.0, -0.3, 1.0, 0.3))
    assert report.coverage == 1.0 and report.violations == []
    assert report.total_time == pytest.approx(1.17 / V)
    assert report.swept_time == pytest.approx(1.17 / V)
    assert report.speed['mean'] == pytest.approx(V) and report.speed['within_tolerance'] == 1.0
    json.dumps(report.to_dict())


def test_a_fast_stretch_leaves_a_hole_that_the_front_wheels_then_touch():
    """
    Twice survey speed for base_link x in [0.2, 0.5] leaves cells x in (0.6, 0.8) unswept.

    A cell at x is under the sensor for base_link in [x - 0.4, x - 0.3]; it is swept at
    speed when that meets the slow stretches x <= 0.2 or x >= 0.5, i.e. x <= 0.6 or
    x >= 0.8. The front wheels (x + 0.2, disc radius 0.01) first reach the cell centre
    0.6025 at base_link 0.3925 and leave the last one (0.7975) after 0.6075; the rear
    wheels never get there.
    """
    t, poses = straight([(-0.45, 0.0), (0.2, 0.0), (0.5, 0.0), (0.72, 0.0)], [V, 2 * V, V])
    report = verify(t, poses, (0.0, -0.3, 1.0, 0.3), speed_window=0.0)
    assert report.uncovered_area == pytest.approx(0.2 * 0.6)
    assert report.uncovered_box == pytest.approx((0.6, -0.3, 0.8, 0.3))
    assert report.coverage == pytest.approx(1.0 - 0.12 / 0.6)
    assert sorted(v.wheel for v in report.violations) == ['front_left', 'front_right']

    def time_at(x):
        return 0.65 / V + (x - 0.2) / (2 * V) if x <= 0.5 else 0.65 / V + 0.3 / (2 * V) + (
            x - 0.5) / V

    for v in report.violations:
        y = 0.2 if v.wheel == 'front_left' else -0.2
        assert v.t_start == pytest.approx(time_at(0.3925), abs=0.02)
        assert v.t_end == pytest.approx(time_at(0.6075), abs=0.02)
        assert v.x == pytest.approx(0.6025, abs=1e-6) and abs(v.y - y) <= 0.0125
    # Every violated cell lies in the hole.
    hole = ~np.isfinite(report.first_swept)
    assert np.all(hole[report.violated]) and report.violated.any()


def test_a_lateral_miss_and_a_step_into_it_are_found_with_wheel_and_time():
    """
    The sensor reaches y = 0.5, the area y = 0.6: a 0.1 m strip is unswept.

    After the lane the robot steps sideways (+y, 0.1 m/s) by 0.35 m: the left wheels
    (y + 0.2, radius 0.01) touch the strip's first cell row (centre 0.5025) once the
    step reaches 0.2925 m, at rear_left x 0.52 and front_left x 0.92; the right wheels
    stay on swept floor.
    """
    t, poses = straight([(-0.45, 0.0), (0.72, 0.0), (0.72, 0.35)], [V, 0.1])
    report = verify(t, poses, (0.0, -0.3, 1.0, 0.6))
    assert report.uncovered_area == pytest.approx(0.1)
    assert report.uncovered_box == pytest.approx((0.0, 0.5, 1.0, 0.6))
    assert sorted(v.wheel for v in report.violations) == ['front_left', 'rear_left']
    lane_end = 1.17 / V
    for v in report.violations:
        assert v.t_start == pytest.approx(lane_end + 0.2925 / 0.1, abs=0.01)
        assert v.t_end == pytest.approx(t[-1])
        assert v.y == pytest.approx(0.5025, abs=1e-6)
        assert abs(v.x - (0.92 if v.wheel == 'front_left' else 0.52)) <= 0.0125
    summary = report.to_dict()
    assert summary['violation_count'] == 2
    assert json.loads(json.dumps(summary))['violations'][0]['wheel'] in NAMES


@pytest.mark.parametrize('turn', [0.0, 0.6])
def test_sparse_recording_is_interpolated_exactly_to_a_cell(turn):
    """Poses 0.2 m apart (twice the sensor depth), slanted, turning: as a dense run sweeps."""
    slant = (math.cos(0.4), math.sin(0.4))
    end = (-0.3 + 1.4 * slant[0], -0.2 + 1.4 * slant[1])

    def run(step):
        t, poses = straight([(-0.3, -0.2), end], [V], step=step)
        poses[:, 2] = 0.4 + turn * (t / t[-1])
        return verify(t, poses, (0.0, 0.0, 0.8, 0.6), speed_tolerance=0.5)

    dense, sparse = run(0.0005), run(0.2)
    swept_dense, swept_sparse = np.isfinite(dense.first_swept), np.isfinite(sparse.first_swept)
    assert 0.3 < dense.coverage < 1.0
    assert np.count_nonzero(swept_dense != swept_sparse) <= 2


def test_a_turn_on_the_spot_sweeps_nothing_and_wheels_on_clean_floor_are_fine():
    """Stopped or turning on the spot is no sweep; wheels outside the area are no violation."""
    t = np.linspace(0.0, 5.0, 501)
    poses = np.column_stack([np.full_like(t, -1.0), np.zeros_like(t), 0.3 * t])
    report = verify(t, poses, (0.0, -0.3, 1.0, 0.3))
    assert report.coverage == 0.0 and report.violations == [] and report.swept_time == 0.0
    with pytest.raises(ValueError, match='increasing'):
        verify(t[::-1], poses, (0.0, -0.3, 1.0, 0.3))


def test_a_triangle_area_counts_only_its_own_floor():
    """
    Triangle (0, 0), (1, 0), (0, 1): the lane sweeps y <= 0.5, leaving its top corner.

    The unswept corner is the triangle (0, 0.5), (0.5, 0.5), (0, 1), 0.125 m^2 of 0.5.
    Back at base_link x = 0.6 the robot steps +y by 0.35 m: rear_left (x = 0.4) enters the
    corner once the step reaches 0.2925 m; front_left (x = 0.8) is then outside the
    triangle (x + y > 1) though inside its bounding box, so it is no violation.
    """
    t, poses = straight([(-0.45, 0.0), (1.1, 0.0), (0.6, 0.0), (0.6, 0.35)], [V, 0.1, 0.1])
    triangle = [0.0, 0.0, 1.0, 0.0, 0.0, 1.0]
    report = verify(t, poses, triangle)
    assert report.area_size == pytest.approx(0.5)
    assert report.uncovered_area == pytest.approx(0.125, abs=0.003)
    assert report.coverage == pytest.approx(0.75, abs=0.006)
    assert report.uncovered_box == pytest.approx((0.0, 0.5, 0.5, 1.0), abs=0.006)
    assert [v.wheel for v in report.violations] == ['rear_left']
    violation = report.violations[0]
    assert violation.t_start == pytest.approx(1.55 / V + 0.5 / 0.1 + 0.2925 / 0.1, abs=0.01)
    assert violation.y == pytest.approx(0.5025, abs=1e-6)
    # The same run over the triangle's vertices in clockwise order, as a (k, 2) array.
    clockwise = verify(t, poses, np.array(triangle).reshape(-1, 2)[::-1])
    assert clockwise.coverage == report.coverage
