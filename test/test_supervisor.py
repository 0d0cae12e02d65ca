"""The Supervisor without ROS: a receiver never trusts its sender, its own controller included."""

from dataclasses import replace
import math

import numpy as np

from swerve_icr_ros.core.controller import ControllerConfig, MasterSlaveController
from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.se2 import Pose2D
from swerve_icr_ros.motion.config import MotionConfig
from swerve_icr_ros.motion.requests import GoalStatus, SupervisorConfig
from swerve_icr_ros.motion.supervisor import Supervisor

PAPER = SwerveGeometry.paper_robot()
STEP = 10_000_000   # 10 ms of odometry stamps, in ns


class BrokenController(MasterSlaveController):
    """A controller whose wheels come out with ``bad`` (NaN, inf or over Psi_max)."""

    def __init__(self, bad: float):
        super().__init__(PAPER, ControllerConfig())
        self.bad = bad

    def wheels(self, *args, **kwargs):
        out = super().wheels(*args, **kwargs)
        drive = np.array(out.drive_speeds, dtype=float)
        drive[1] = self.bad
        return replace(out, drive_speeds=drive)


def drive_a_while(supervisor, cycles=100):
    """Answer ``cycles`` odometry messages at the origin; return the last output."""
    output = None
    for k in range(1, cycles + 1):
        output = supervisor.update(Pose2D(0.0, 0.0, 0.0), k * STEP)
    return output


def test_a_non_finite_or_over_limit_command_is_never_sent():
    """NaN, inf or 2 Psi_max from the controller: the stop goes out, the goal is ABORTED."""
    for bad in (math.nan, math.inf, 2.0 * PAPER.max_wheel_speed):
        supervisor = Supervisor(BrokenController(bad), SupervisorConfig(), MotionConfig(),
                                'odom')
        supervisor.update(Pose2D(0.0, 0.0, 0.0), 0)
        record = supervisor.submit_goal(Pose2D(1.0, 0.0, 0.0), 'odom', 0, 1)
        assert record.status is GoalStatus.ACCEPTED
        output = drive_a_while(supervisor)
        assert all(v == 0.0 for v in output.drive_speeds)   # the hold, never the bad value
        assert supervisor.record.status is GoalStatus.ABORTED
        assert 'non-finite or over-limit' in supervisor.record.reason
        assert supervisor.fault and supervisor.aborted_commands >= 1


def test_a_good_controller_never_faults_and_a_new_goal_clears_a_fault():
    """The real controller drives without a fault; after one, a new goal clears it."""
    broken = BrokenController(math.nan)
    supervisor = Supervisor(broken, SupervisorConfig(), MotionConfig(), 'odom')
    supervisor.update(Pose2D(0.0, 0.0, 0.0), 0)
    supervisor.submit_goal(Pose2D(1.0, 0.0, 0.0), 'odom', 0, 1)
    drive_a_while(supervisor, 20)
    assert supervisor.fault
    broken.bad = 0.5   # the controller mended
    supervisor.submit_goal(Pose2D(1.0, 0.0, 0.0), 'odom', 0, 1)
    output = drive_a_while(supervisor, 50)
    assert not supervisor.fault
    assert max(abs(v) for v in output.drive_speeds) > 0.1
    assert supervisor.record.status is GoalStatus.EXECUTING
