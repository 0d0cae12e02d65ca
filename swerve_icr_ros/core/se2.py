"""
Planar rigid-body helpers: angles, rotations and exact SE(2) integration.

Every other module takes its angle wrap, rotation and pose integration from here, so that
there is one definition of each.
"""

from dataclasses import dataclass
import math

import numpy as np

#: The 90-degree turn J = [[0, -1], [1, 0]]: J @ v is v rotated a quarter turn to the left.
J = np.array([[0.0, -1.0], [1.0, 0.0]])


def wrap_angle(angle):
    """
    Wrap an angle (or an array of angles) to (-pi, pi].

    pi - ((pi - angle) mod 2*pi): the remainder lies in [0, 2*pi), so the result lies in
    (-pi, pi]; pi maps to pi and -pi maps to pi.
    """
    if isinstance(angle, float):
        # One number (the heading error of every cycle): math is 20x faster than numpy.
        # remainder() is exact and lies in [-pi, pi]; -pi is outside, and is pi.
        wrapped = math.remainder(angle, 2.0 * math.pi)
        return math.pi if wrapped <= -math.pi else wrapped
    wrapped = math.pi - np.remainder(math.pi - angle, 2.0 * math.pi)
    # The remainder rounds up to 2*pi for an angle a hair above pi (pi + 1 ulp): -pi is
    # outside the interval, and is pi.
    return wrapped + 2.0 * math.pi * (wrapped <= -math.pi)


def rotation(theta: float) -> np.ndarray:
    """Return R(theta) = [[cos, -sin], [sin, cos]], the rotation from base_link to odom."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: position (m) and heading (rad) of base_link in the odom frame."""

    x: float
    y: float
    theta: float

    def as_array(self) -> np.ndarray:
        """Return the state vector x = (x, y, theta) of the paper's eq. 13."""
        return np.array([self.x, self.y, self.theta])

    def is_finite(self) -> bool:
        """Return True when every component is a finite number."""
        return all(math.isfinite(v) for v in (self.x, self.y, self.theta))


def integrate_body_twist(pose: Pose2D, vx: float, vy: float, omega: float,
                         dt: float) -> Pose2D:
    """
    Move ``pose`` by a body-frame twist held constant for ``dt`` (the SE(2) exponential).

    With d = (vx, vy)*dt and a = omega*dt, the displacement in the body frame is
    [[sin a / a, -(1 - cos a) / a], [(1 - cos a) / a, sin a / a]] @ d; it is rotated into
    odom by R(theta) and the heading advances by a. Exact for a constant twist, so the
    integrated path of a pure rotation stays on its circle however long dt is.
    """
    a = omega * dt
    dx, dy = vx * dt, vy * dt
    if abs(a) < 1e-9:
        # Taylor series of sin(a)/a and (1 - cos a)/a, accurate to machine precision here.
        s, c = 1.0 - a * a / 6.0, a / 2.0
    else:
        s, c = math.sin(a) / a, (1.0 - math.cos(a)) / a
    local_x = s * dx - c * dy
    local_y = c * dx + s * dy
    ct, st = math.cos(pose.theta), math.sin(pose.theta)
    return Pose2D(pose.x + ct * local_x - st * local_y,
                  pose.y + st * local_x + ct * local_y,
                  float(wrap_angle(pose.theta + a)))


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """
    Return the yaw (rotation about z) of a quaternion, in (-pi, pi].

    The quaternion need not be unit (a hand-typed goal pose rarely is): both arguments of
    atan2 scale with its squared norm, so the yaw is that of the normalized quaternion.
    """
    return float(wrap_angle(math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)))


def quaternion_from_yaw(yaw: float) -> tuple:
    """Return the unit quaternion (x, y, z, w) of a pure rotation by ``yaw`` about z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))
