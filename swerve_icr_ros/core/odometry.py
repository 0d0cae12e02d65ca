"""
Wheel odometry: the pose from measured wheel angles and steer angles (no ROS).

The same code serves the simulated and the real hardware node, so that both publish the
odometry a real robot would.
"""

from typing import Optional, Sequence

import numpy as np

from swerve_icr_ros.core.kinematics import ForwardKinematics, SwerveGeometry
from swerve_icr_ros.core.se2 import integrate_body_twist, Pose2D


class WheelOdometry:
    """
    Integrates wheel displacements into a pose, and wheel rates into a twist.

    Each cycle the change of every wheel angle, times r along the module's steer angle, is
    a displacement; the least-squares rigid displacement of the chassis (forward
    kinematics) is integrated exactly on SE(2). Integrating positions rather than rates
    loses nothing between samples, as in WPILib's odometry.
    """

    def __init__(self, geometry: SwerveGeometry, pose: Pose2D = Pose2D(0.0, 0.0, 0.0)):
        """Start at ``pose``; the first :meth:`update` only takes the wheel angles."""
        self.kinematics = ForwardKinematics(geometry)
        self.pose = pose
        self.body_twist = np.zeros(3)
        self.scrub = 0.0
        self._last_wheel_angles: Optional[np.ndarray] = None

    def reset(self, pose: Pose2D) -> None:
        """Set the pose; the next update starts integrating from here."""
        self.pose = pose
        self._last_wheel_angles = None

    def update(self, steer_angles: Sequence[float], wheel_angles: Sequence[float],
               wheel_rates: Sequence[float]) -> Pose2D:
        """
        Advance the pose by what the wheels turned since the last call, and return it.

        The twist (base_link, from ``wheel_rates``) and its scrub RMS (m/s) are kept in
        :attr:`body_twist` and :attr:`scrub`.
        """
        wheel_angles = np.asarray(wheel_angles, dtype=float)
        self.body_twist, self.scrub = self.kinematics.body_twist(wheel_rates, steer_angles)
        if self._last_wheel_angles is not None:
            delta, _ = self.kinematics.body_twist(wheel_angles - self._last_wheel_angles,
                                                  steer_angles)
            self.pose = integrate_body_twist(self.pose, delta[0], delta[1], delta[2], 1.0)
        self._last_wheel_angles = wheel_angles
        return self.pose
