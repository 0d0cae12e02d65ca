"""
Planning time of the time-optimal profile, against the budget of goal acceptance.

A goal (the paper's line, (0, 0, 0) -> (1, 1, 1)) and a 10-waypoint path are planned with
the paper's robot and a_max = 20 rad/s^2; the acceleration limiter's cycle is timed too.
Reported as ratios: to the 50 ms a node may spend at goal acceptance, and to one
controller cycle (MasterSlaveController.update) measured in the same run.
"""

import timeit

import numpy as np

from swerve_icr_ros.core.controller import ControllerConfig, MasterSlaveController
from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.se2 import Pose2D
from swerve_icr_ros.motion.limits import ChassisAccelerationLimiter
from swerve_icr_ros.motion.time_optimal import TimeOptimalPlanner

BUDGET_MS = 50.0


def _best_ms(fn, number, repeat=5):
    return 1e3 * min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def run() -> str:
    """Measure planning, limiting and a controller cycle in one process; return the report."""
    geometry = SwerveGeometry.paper_robot()
    planner = TimeOptimalPlanner(geometry, 20.0)
    unlimited = TimeOptimalPlanner(geometry, None)
    path = np.random.default_rng(9).uniform(-2.0, 2.0, (11, 3))   # 10 segments
    goal_ms = _best_ms(lambda: planner.plan_goal((0, 0, 0), (1, 1, 1)), 20)
    path_ms = _best_ms(lambda: planner.plan(path), 3)
    controller = MasterSlaveController(geometry, ControllerConfig(kp=4.0))
    controller.set_goal(Pose2D(1.0, 1.0, 1.0), Pose2D(0.0, 0.0, 0.0))
    cycle_ms = _best_ms(lambda: controller.update(Pose2D(0.2, 0.1, 0.3)), 2000)
    limiter = ChassisAccelerationLimiter(geometry, 20.0)
    desired = [(0.5, 0.2, 0.3), (-0.5, 0.1, -0.2)]
    limit_ms = _best_ms(lambda: [limiter.limit(d, 0.3, 0.01) for d in desired], 1000) / 2
    with_a = planner.plan_goal((0, 0, 0), (1, 1, 1)).duration
    without_a = unlimited.plan_goal((0, 0, 0), (1, 1, 1)).duration
    lines = [
        'Time-optimal profile (paper robot, a_max = 20 rad/s^2, 500 samples per line; '
        'best of 5)',
        f'  plan the paper goal (one line)        : {goal_ms:8.2f} ms  '
        f'= {goal_ms / BUDGET_MS:6.3f} x the {BUDGET_MS:.0f} ms budget, '
        f'{goal_ms / cycle_ms:7.0f} controller cycles',
        f'  plan a 10-waypoint path (10 lines)    : {path_ms:8.2f} ms  '
        f'= {path_ms / BUDGET_MS:6.3f} x the budget, {path_ms / cycle_ms:7.0f} cycles',
        f'  acceleration limiter, one command     : {1e3 * limit_ms:8.2f} us  '
        f'= {limit_ms / cycle_ms:6.2f} x one controller cycle ({1e3 * cycle_ms:.1f} us)',
        f'  paper line, time-optimal duration     : {without_a:8.3f} s under Psi_max alone, '
        f'{with_a:.3f} s with a_max (issue: 2.06 s, 2.56 s)',
    ]
    return '\n'.join(lines)


if __name__ == '__main__':
    print(run())
