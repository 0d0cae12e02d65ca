"""The demo's motion numbers on made-up runs whose answers are known in closed form."""

import math

import numpy as np
import pytest

from swerve_icr_ros.analysis.figures import Run
from swerve_icr_ros.analysis.motion_figures import (arrival_time, cross_track, drive_rates,
                                                    goal_row, heading_error, markdown_table,
                                                    overshoot, path_row, PathRun)
from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.se2 import Pose2D

PAPER = SwerveGeometry.paper_robot()
DT = 0.001


def goal_run(pose, drive=None):
    """Return a Run to (1, 1, 1) through ``pose`` sampled every DT."""
    t = DT * np.arange(len(pose))
    drive = np.zeros((len(t), 4)) if drive is None else drive
    return Run('made up', PAPER, t, np.asarray(pose, float), drive, np.zeros((len(t), 4)),
               np.zeros((len(t), 3)), Pose2D(1.0, 1.0, 1.0), 1.0)


def test_arrival_of_an_exponential_approach():
    """All three states 1 - exp(-t/tau): within 1 mm once sqrt(2) e^(-t/tau) <= 1e-3."""
    tau = 0.5
    t = DT * np.arange(8000)
    share = 1.0 - np.exp(-t / tau)
    run = goal_run(np.column_stack([share, share, share]))
    expected = tau * math.log(math.sqrt(2.0) / 1e-3)   # the position binds before 1 mrad
    assert arrival_time(run) == pytest.approx(expected, abs=1.5 * DT)
    row = goal_row(run, bound=expected / 2.0)
    assert row['ratio to the bound'] == pytest.approx(2.0, abs=1e-2)
    assert row['overshoot (mm)'] == 0.0 and row['overshoot (mrad)'] == 0.0


def test_never_arrives_and_overshoot_along_the_step():
    """Past the goal by 3 mm along the diagonal and 2 mrad in heading, then 4 mm short."""
    past = 1.0 + 3e-3 / math.sqrt(2.0)
    run = goal_run([(0.0, 0.0, 0.0), (past, past, 1.002), (0.997, 0.997, 0.999)])
    assert math.isnan(arrival_time(run))
    assert overshoot(run) == pytest.approx((3.0, 2.0), abs=1e-9)
    assert 'never' in markdown_table([goal_row(run, 1.0)])


def test_a_steer_flip_is_no_change_of_wheel_speed():
    """A drive from +5 to -5 rad/s (the wheel turned half a turn) is zero |d psi/dt|."""
    t = np.array([0.0, 0.01, 0.02])
    drive = np.array([[5.0] * 4, [-5.0] * 4, [-5.1] * 4])
    assert drive_rates(t, drive) == pytest.approx(np.array([[0.0] * 4, [10.0] * 4]))


def test_cross_track_heading_and_speed_on_an_l_path():
    """An L: 1 mm left of the first leg, then 2 mm right of the second; 0.05 m/s."""
    speed = 0.05
    first = np.column_stack([np.arange(0.0, 1.0, speed * DT * 10), np.full(2000, 1e-3)])
    second = np.column_stack([np.full(1000, 1.0 + 2e-3), np.arange(0.0, 0.5, speed * DT * 10)])
    pose = np.column_stack([np.vstack([first, second]), np.full(3000, 0.001)])
    t = 10 * DT * np.arange(len(pose))
    run = PathRun('L', t, pose, np.zeros((len(t), 4)),
                  np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.5, 0.0]]), speed, 0.05)
    index, along, across = cross_track(run)
    assert set(index[:1900]) == {0} and set(index[2100:]) == {1}
    assert across[100:1900] == pytest.approx(1e-3) and across[2100:2900] == pytest.approx(-2e-3)
    assert heading_error(run) == pytest.approx(0.001)
    row = path_row(run)
    assert row['cross-track peak (mm)'] == pytest.approx(2.0)
    assert row['cross-track RMS (mm)'] == pytest.approx(
        math.sqrt((1800 * 1.0 + 800 * 4.0) / 2600), rel=0.02)
    assert row['speed min (% of path_speed)'] == pytest.approx(100.0)
    assert row['heading error peak (mrad)'] == pytest.approx(1.0)
