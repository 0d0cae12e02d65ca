"""
Compute time of one full controller cycle, against robotpy-wpimath's swerve chain.

Ours: MasterSlaveController.update(pose): pose error with the heading wrapped, u_tilde,
G^-1, master and slaves, wheel speeds and angles, desaturation and the robot-wide steer
flip. WPILib's: the same proportional law in Python, then ChassisSpeeds from field-relative
speeds, SwerveDrive4Kinematics.toSwerveModuleStates, desaturateWheelSpeeds and
SwerveModuleState.optimize per module. Both run in this process, interleaved, and the result
is a ratio, which a shared machine's load changes far less than absolute times.
"""

import math
import timeit

from swerve_icr_ros.core.controller import ControllerConfig, MasterSlaveController, pose_error
from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.se2 import Pose2D

GOAL = Pose2D(1.0, 1.0, 1.0)
POSES = [Pose2D(0.1 * k, 0.05 * k, 0.08 * k) for k in range(10)]


def _ours():
    geometry = SwerveGeometry.paper_robot()
    controller = MasterSlaveController(geometry, ControllerConfig(kp=4.0))
    controller.set_goal(GOAL, POSES[0])

    def cycle():
        for pose in POSES:
            controller.update(pose)
    return cycle


def _wpimath():
    from wpimath.geometry import Rotation2d, Translation2d
    from wpimath.kinematics import ChassisSpeeds, SwerveDrive4Kinematics

    geometry = SwerveGeometry.paper_robot()
    kinematics = SwerveDrive4Kinematics(*[Translation2d(float(x), float(y))
                                          for x, y in geometry.positions])
    kp = 4.0
    max_speed = geometry.max_ground_speed
    current = [Rotation2d(0.0)] * 4

    def cycle():
        nonlocal current
        for pose in POSES:
            error = pose_error(GOAL, pose)
            speeds = ChassisSpeeds.fromFieldRelativeSpeeds(
                kp * error[0], kp * error[1], kp * error[2], Rotation2d(pose.theta))
            states = kinematics.toSwerveModuleStates(speeds)
            states = SwerveDrive4Kinematics.desaturateWheelSpeeds(states, max_speed)
            for state, angle in zip(states, current):
                state.optimize(angle)
            current = [s.angle for s in states]
    return cycle


def _per_cycle_us(fn, repeat=7, number=200):
    best = min(timeit.repeat(fn, repeat=repeat, number=number))
    return 1e6 * best / (number * len(POSES))


def run() -> str:
    """Measure both chains in one process and return the report."""
    ours, theirs = _ours(), _wpimath()
    ours(), theirs()  # warm up
    rounds = [(_per_cycle_us(ours), _per_cycle_us(theirs)) for _ in range(3)]
    ours_us = min(r[0] for r in rounds)
    theirs_us = min(r[1] for r in rounds)
    lines = [
        'Controller cycle compute time (one process, best of 3x7 rounds of 200x10 cycles)',
        f'  swerve_icr_ros MasterSlaveController.update : {ours_us:8.2f} us',
        f'  robotpy-wpimath SwerveDrive4Kinematics chain: {theirs_us:8.2f} us',
        f'  ratio ours / wpimath                        : {ours_us / theirs_us:8.2f}',
        f'  cycles per second, ours                     : {1e6 / ours_us:8.0f}'
        f'  ({1e6 / ours_us / 100.0:.0f}x a 100 Hz loop)',
    ]
    assert math.isfinite(ours_us) and math.isfinite(theirs_us)
    return '\n'.join(lines)
