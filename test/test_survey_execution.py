"""Driving a survey plan without ROS: time limits, cruise speeds, the verdict; sim_session."""

from pathlib import Path

import numpy as np
import pytest

from swerve_icr_ros.analysis.sim_session import (
    failed_exits, LOCKSTEP, parameter_argument, SimSession)
from swerve_icr_ros.survey.execution import (cruise_speeds, footprint_over_area,
                                             segment_timeout, SegmentResult, survey_problems)

V = 0.0508
FOOTPRINT = (0.6, -0.6, 0.7, 0.6)


def test_segment_timeout_is_twice_the_estimate_plus_ten_seconds():
    """12.5 s estimated -> 35 s allowed."""
    assert segment_timeout(12.5) == pytest.approx(35.0)
    assert segment_timeout(0.0) == pytest.approx(10.0)


def two_speed_run(v1: float, v2: float):
    """Translate along x at v1 for 5 s, then v2 for 5 s, sampled at 100 Hz."""
    t = np.linspace(0.0, 10.0, 1001)
    x = np.where(t <= 5.0, v1 * t, 5.0 * v1 + v2 * (t - 5.0))
    return t, np.column_stack([x, np.zeros_like(t), np.zeros_like(t)])


def test_cruise_speeds_count_only_the_sensor_over_the_area():
    """
    0.05 m/s for 5 s then 0.052 m/s; the area is under the sensor from t = 1.05 to 8.95 s.

    The sensor bar [0.6, 0.7] passes x = 0.7525 at t = 1.05 s and its back leaves
    x = 1.0554 at t = 8.95 s (0.6 + 0.25 + 3.95 x 0.052), so the recorded intervals from
    1.06 to 8.94 s count: 3.94 s at each speed. The windowed speed ramps symmetrically
    around t = 5 s, so the time-weighted mean is (0.05 + 0.052) / 2 = 0.051.
    """
    t, poses = two_speed_run(0.05, 0.052)
    area = np.array([[0.7525, -0.3], [1.0554, -0.3], [1.0554, 0.3], [0.7525, 0.3]])
    cruise = cruise_speeds(t, poses, FOOTPRINT, area, 0.0, 10.0)
    assert cruise['mean'] == pytest.approx(0.051, rel=1e-9)
    assert cruise['min'] == pytest.approx(0.05, rel=1e-9)
    assert cruise['max'] == pytest.approx(0.052, rel=1e-9)
    assert cruise['from'] == pytest.approx(1.06) and cruise['to'] == pytest.approx(8.94)
    assert cruise_speeds(t, poses, FOOTPRINT, area, 9.5, 10.0) is None


def test_footprint_over_area_by_separating_axes():
    """Apart, touching (apart), overlapping, turned 90 degrees, and a diamond off a corner."""
    area = np.array([[1.0, -0.3], [1.4, -0.3], [1.4, 0.3], [1.0, 0.3]])
    poses = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.31, 0.0, 0.0],
                      [1.5, -0.35, np.pi / 2]])
    assert footprint_over_area(poses, FOOTPRINT, area).tolist() == [False, False, True, True]
    # A 0.1 m square turned 45 degrees, centre 0.06 m left of and above the corner (1.0,
    # 0.3): L1 distance 0.12 > half diagonal 0.0707, although the bounding boxes overlap.
    square = (-0.05, -0.05, 0.05, 0.05)
    diamond = np.array([[0.94, 0.36, np.pi / 4], [0.97, 0.33, np.pi / 4]])
    assert footprint_over_area(diamond, square, area).tolist() == [False, True]


def result(index, kind='survey', outcome='succeeded', cruise=None, reason=''):
    """Return a SegmentResult with a plain label."""
    return SegmentResult(index, f'lane {index + 1}', kind, V, outcome, reason, 1.0, 2.0,
                         cruise)


def test_a_complete_verified_survey_has_no_problems():
    """All succeeded, 99.6 % covered, no violation, cruise within 2 %: nothing to report."""
    cruise = {'mean': V, 'min': 0.99 * V, 'max': 1.01 * V}
    results = [result(0, 'transit'), result(1, cruise=cruise)]
    assert survey_problems(results, 0.996, 0, V) == []


def test_every_shortfall_is_named():
    """An abort with its reason, the skipped rest, low coverage, violations, a slow lane."""
    slow = {'mean': 0.97 * V, 'min': 0.97 * V, 'max': V}
    results = [result(0, cruise=slow), result(1, outcome='aborted',
                                              reason='path outside the workspace'),
               result(2, 'transit', outcome='not run'), result(3, outcome='not run')]
    problems = survey_problems(results, 0.9, 3, V)
    text = '\n'.join(problems)
    assert 'segment 2 (lane 2, survey) aborted: path outside the workspace' in text
    assert '2 segment(s) not run' in text
    assert 'coverage 90.000 % is below 99.5 %' in text
    assert '3 wheel violation(s)' in text
    assert 'segment 1 (lane 1) swept the area at' in text
    assert len(problems) == 5


def test_parameter_arguments_are_yaml_values():
    """Booleans lower case, floats exact, lists in brackets."""
    assert parameter_argument('lockstep', True) == 'lockstep:=true'
    assert parameter_argument('initial_x', 0.1) == 'initial_x:=0.1'
    assert parameter_argument('area', [1.0, -0.3, 2]) == 'area:=[1.0,-0.3,2]'
    with pytest.raises(ValueError, match='initial_y'):
        parameter_argument('initial_y', float('nan'))


def test_the_simulation_gets_lockstep_and_overrides_after_the_files(tmp_path):
    """Files in order, then the ROS args, then -p values (an override wins over LOCKSTEP)."""
    files = [Path('a.yaml'), Path('b.yaml')]
    session = SimSession(files, tmp_path, {'sim_hardware': {'real_time_factor': 2.0},
                                           'controller': {'kp': 2.0}},
                         ros_args=['-r', '__ns:=/robot'])
    sim = session.command('sim_hardware')
    args = sim[sim.index('--ros-args'):]
    assert args[:7] == ['--ros-args', '--params-file', 'a.yaml', '--params-file', 'b.yaml',
                        '-r', '__ns:=/robot']
    assert 'lockstep:=true' in args and 'publish_clock:=true' in args
    assert 'real_time_factor:=2.0' in args
    assert f'real_time_factor:={LOCKSTEP["real_time_factor"]!r}' not in args
    controller = session.command('controller')
    assert controller[-4:] == ['-p', 'odom_timeout:=10.0', '-p', 'kp:=2.0']
    assert 'lockstep:=true' not in controller
    with pytest.raises(ValueError, match='unknown executable'):
        SimSession(files, tmp_path, {'hardware': {}})
    with pytest.raises(FileNotFoundError, match='a.yaml'):
        session.start()


def test_failed_exits_name_the_child():
    """Code 0 is clean; 1 and a kill are named."""
    assert failed_exits({'sim_hardware': 0, 'controller': 0}) == []
    assert failed_exits({'sim_hardware': 1, 'controller': -9}) == [
        'sim_hardware ended with code 1', 'controller ended with code -9 (killed: no end '
        'on SIGINT)']
