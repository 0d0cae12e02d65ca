"""
Planning time of the time-optimal profile, and the paper's goal through the lagging plant.

A goal (the paper's line, (0, 0, 0) -> (1, 1, 1)) and a 10-waypoint path are planned with
the paper's robot and a_max = 20 rad/s^2; the acceleration limiter's cycle is timed too.
Reported as ratios: to the 50 ms a node may spend at goal acceptance, and to one
controller cycle (MasterSlaveController.update) measured in the same run. Then the
MotionCommander drives the core plant (default lags: steer 0.05 s and 6 rad/s, drive
0.1 s) at 100 Hz, without ROS: time until the pose stays within 1 mm and 1 mrad, its ratio
to the time-optimal bound, overshoot along the line, peak |psi| and peak |d psi/dt|.
Last, the same goal through the real nodes (the demo's lockstep session), checked against
the issue's targets.
"""

import math
import os
from pathlib import Path
import tempfile
import timeit
from types import SimpleNamespace

import numpy as np

from swerve_icr_ros.core.controller import (
    ControllerConfig, MasterSlaveController, pose_error, steer_alignment_scale)
from swerve_icr_ros.core.kinematics import (
    master_input_from_twist, rigid_point_velocities, SteerAngleOptimizer, SwerveGeometry,
    wheel_commands)
from swerve_icr_ros.core.plant import PlantConfig, SwervePlant
from swerve_icr_ros.core.se2 import Pose2D
from swerve_icr_ros.motion.commander import MotionCommander
from swerve_icr_ros.motion.config import MotionConfig
from swerve_icr_ros.motion.limits import ChassisAccelerationLimiter
from swerve_icr_ros.motion.time_optimal import TimeOptimalPlanner

BUDGET_MS = 50.0


def _best_ms(fn, number, repeat=5):
    return 1e3 * min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def _through_plant(geometry, profile, seconds=12.0, dt=0.01):
    """Return (settle s, overshoot mm, peak |psi|, peak |d psi/dt|) of the paper's goal."""
    goal = Pose2D(1.0, 1.0, 1.0)
    commander = MotionCommander(geometry, MotionConfig(motion_profile=profile))
    plant = SwervePlant(geometry, PlantConfig())
    steering = SteerAngleOptimizer(geometry.module_count)
    commander.go_to(goal, plant.pose)
    direction = goal.as_array() / np.linalg.norm(goal.as_array())
    alignment, previous, peak_rate, peak_speed = 1.0, np.zeros(4), 0.0, 0.0
    overshoot, settle = 0.0, None
    for k in range(int(seconds / dt)):
        pose = plant.pose
        step = commander.update(pose, k * dt, alignment)
        u = master_input_from_twist(geometry.positions[geometry.master], pose.theta,
                                    step.u_tilde)
        velocities = rigid_point_velocities(geometry.points_from_master, pose.theta,
                                            complex(u[0], u[1]), u[2])
        speeds, angles = wheel_commands(velocities, pose.theta, geometry.wheel_radius)
        drive, steer = steering.optimize(speeds, angles)
        alignment = steer_alignment_scale(steer, plant.steer_angles,
                                          np.array(speeds) >= steering.hold_speed)
        peak_speed = max(peak_speed, float(np.max(np.abs(drive))))
        peak_rate = max(peak_rate, float(np.max(np.abs(np.abs(drive) - previous))) / dt)
        previous = np.abs(drive)
        plant.command(steer, drive)
        plant.step(dt)
        error = pose_error(goal, plant.pose)
        overshoot = max(overshoot, -float(np.dot(error, direction)))
        inside = math.hypot(error[0], error[1]) <= 1e-3 and abs(error[2]) <= 1e-3
        settle = (settle if settle is not None else (k + 1) * dt) if inside else None
    return settle, 1e3 * overshoot, peak_speed, peak_rate


def _through_nodes(geometry, bound: float) -> list:
    """
    Drive the paper goal with time_optimal through the real nodes (the demo's sessions).

    Returns report lines against the issue's targets: arrival within 1.2 x the bound,
    overshoot <= 1 mm, peak |psi| <= Psi_max, peak |d psi/dt| <= 1.01 a_max.
    """
    import rclpy

    from swerve_icr_ros.analysis.demo import drive_once
    from swerve_icr_ros.analysis.figures import Run
    from swerve_icr_ros.analysis.motion_figures import goal_row
    from swerve_icr_ros.nodes.send_goal import send_goal
    from swerve_icr_ros.resources import config_file

    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    goal = Pose2D(1.0, 1.0, 1.0)
    rclpy.init(args=[])
    try:
        with tempfile.TemporaryDirectory() as folder:
            recorder = drive_once(
                SimpleNamespace(output=Path(folder)), config_file('swerve.yaml'), 'bench',
                {'motion_profile': 'time_optimal'},
                lambda node, ex: send_goal(node, ex, goal.x, goal.y, goal.theta, 'odom',
                                           timeout=20.0),
                lambda r, t0: r.latest_truth() >= t0 + 6e9)
    finally:
        rclpy.try_shutdown()
    t, pose, steer, drive, u = recorder.series(geometry, True)
    row = goal_row(Run('nodes', geometry, t, pose, drive, steer, u, goal, 0.0), bound)
    a_max = MotionConfig().max_wheel_acceleration
    checks = [
        (row['ratio to the bound'] <= 1.2, 'within 1 mm / 1 mrad from '
         f"{row['t within 1 mm & 1 mrad (s)']:.3f} s = {row['ratio to the bound']:.3f} x the "
         f'bound {bound:.3f} s (target <= 1.2 x = {1.2 * bound:.3f} s)'),
        (row['overshoot (mm)'] <= 1.0, f"overshoot {row['overshoot (mm)']:.3f} mm, "
         f"{row['overshoot (mrad)']:.3f} mrad (target <= 1 mm)"),
        (row['peak abs(psi) (rad/s)'] <= geometry.max_wheel_speed,
         f"peak |psi| {row['peak abs(psi) (rad/s)']:.3f} rad/s (Psi_max "
         f'{geometry.max_wheel_speed:g})'),
        (row['peak abs(dpsi/dt) (rad/s^2)'] <= 1.01 * a_max,
         f"peak |d psi/dt| {row['peak abs(dpsi/dt) (rad/s^2)']:.2f} rad/s^2 "
         f'(max_wheel_acceleration {a_max:g}, 1 % slack)'),
        (True, f"final error {row['final error (mm)']:.3f} mm, "
         f"{row['final error (mrad)']:.3f} mrad"),
    ]
    return [f'  {"ok  " if ok else "MISS"} {text}' for ok, text in checks]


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
        'Paper goal through the core plant (lags: steer 0.05 s, 6 rad/s; drive 0.1 s), '
        'MotionCommander defaults',
    ]
    for profile in ('time_optimal', 'paper'):
        settle, overshoot, peak_speed, peak_rate = _through_plant(geometry, profile)
        settled = (f'{settle:6.2f} s = {settle / with_a:5.2f} x the bound'
                   if settle is not None else '  not within 12 s')
        lines.append(f'  {profile:12s}: within 1 mm / 1 mrad from {settled}, overshoot '
                     f'{overshoot:5.2f} mm, peak |psi| {peak_speed:5.2f} rad/s, '
                     f'peak |d psi/dt| {peak_rate:5.1f} rad/s^2')
    lines.append('Paper goal through the nodes (sim_hardware + controller in lockstep, '
                 'default lags), time_optimal:')
    lines += _through_nodes(geometry, with_a)
    return '\n'.join(lines)


if __name__ == '__main__':
    print(run())
