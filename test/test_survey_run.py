"""
``survey --sim`` end to end: the real nodes as processes, lockstep, faster than real time.

A small area (0.4 m x 0.6 m, one lane) keeps the wall time short. Coverage and the wheels
are checked from the recorded ground truth by a derivation of this test's own: the robot
only translates at heading 0, so the sensor bar [0.6, 0.7] x [-0.6, 0.6] sweeps the area
[1.0, 1.4] x [-0.3, 0.3] whole once base_link passes x = 0.3 .. 0.8 at survey speed with
|y| <= 0.3, and the wheel contact discs (radius 0.02 m around (+-0.5, +-0.5)) must stay off
the area altogether.
"""

import json
from pathlib import Path
import subprocess
import sys

import numpy as np

V = 0.0508
AREA = (1.0, -0.3, 1.4, 0.3)
WHEELS = np.array([[-0.5, 0.5], [0.5, 0.5], [0.5, -0.5], [-0.5, -0.5]])
CONTACT_RADIUS = 0.02


def survey(env, output: Path, *parameters: str, timeout: float = 120.0):
    """Run ``survey --sim`` with ``-p`` parameters; return (exit code, output text)."""
    installed = Path(sys.executable).parent / 'survey'
    command = ([str(installed)] if installed.is_file()
               else [sys.executable, '-m', 'swerve_icr_ros.analysis.survey_run'])
    ros = ['--ros-args', '-p', 'area:=[' + ','.join(map(str, AREA)) + ']']
    for item in parameters:
        ros += ['-p', item]
    done = subprocess.run(command + ['--sim', '--output', str(output)] + ros, env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          timeout=timeout)
    return done.returncode, done.stdout


def rectangle_distance(points: np.ndarray, box) -> np.ndarray:
    """Return the distance of each point to the rectangle box (0 inside)."""
    dx = np.maximum.reduce([box[0] - points[:, 0], np.zeros(len(points)),
                            points[:, 0] - box[2]])
    dy = np.maximum.reduce([box[1] - points[:, 1], np.zeros(len(points)),
                            points[:, 1] - box[3]])
    return np.hypot(dx, dy)


def test_a_small_survey_covers_the_area_and_keeps_the_wheels_off_it(domain_env, tmp_path):
    """Exit 0; from ground truth: a gapless sweep at 2 in/s over the area, wheels clear."""
    code, text = survey(domain_env, tmp_path)
    assert code == 0, text
    assert 'complete and verified' in text
    run = np.loadtxt(tmp_path / 'recording.csv', delimiter=',')
    t, pose = run[:, 0], run[:, 1:]
    assert np.all(np.diff(t) > 0) and t[-1] > 10.0
    assert np.abs(pose[:, 2]).max() < 0.01   # pure translation at heading 0
    for wheel in WHEELS:   # body to odom at heading ~0, the error bounded by 0.01 rad x 0.71 m
        contact = pose[:, :2] + wheel
        assert rectangle_distance(contact, AREA).min() > CONTACT_RADIUS + 0.01
    speed = np.hypot(*np.diff(pose[:, :2], axis=0).T) / np.diff(t)
    sweeping = (np.abs(speed - V) <= 0.05 * V) & (np.abs(pose[1:, 1]) <= 0.3)
    x = pose[1:, 0][sweeping]
    assert x.min() <= 0.3 and x.max() >= 0.8
    assert np.diff(np.sort(x[(x >= 0.3) & (x <= 0.8)])).max() < 0.005   # no gap in the sweep
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['coverage'] >= 0.995 and report['violation_count'] == 0
    lane = next(r for r in report['segment_results'] if r['kind'] == 'survey')
    assert abs(lane['cruise']['mean'] - V) <= 0.02 * V
    for name in ('coverage.png', 'speed.png'):
        assert (tmp_path / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    for log in ('sim_hardware.log', 'controller.log'):
        assert (tmp_path / log).stat().st_size > 0


def test_a_sensor_narrower_than_the_track_is_refused_with_the_reason(domain_env, tmp_path):
    """A 0.6 m sensor bar cannot hold the 1.04 m wheel track: exit 1, the reason printed."""
    code, text = survey(domain_env, tmp_path, 'footprint:=[0.6,-0.3,0.7,0.3]')
    assert code == 1
    assert 'survey refused' in text and 'does not hold the wheel track' in text
    assert 'does not hold the wheel track' in (tmp_path / 'report.md').read_text()


def test_a_segment_the_controller_refuses_stops_the_survey_and_is_named(domain_env, tmp_path):
    """
    A workspace ending at x = 0.6 m: lane 1 (to 0.821 m) refused, the survey stopped.

    The approach (to x = 0.279 m) is driven; the report names lane 1 and the reason; exit 1.
    """
    code, text = survey(domain_env, tmp_path, 'workspace:=[-5.0,-5.0,0.6,5.0]')
    assert code == 1, text
    report = json.loads((tmp_path / 'report.json').read_text())
    outcomes = [(r['label'], r['outcome']) for r in report['segment_results']]
    assert outcomes == [('approach', 'succeeded'), ('lane 1', 'aborted'),
                        ('return 1', 'not run')]
    lane = report['segment_results'][1]
    assert 'workspace' in lane['reason']
    assert any('segment 2 (lane 1, survey) aborted' in note for note in report['notes'])
