"""
Wheel speed and acceleration limits applied to the chassis command, so the ICR is kept.

Why at chassis level: limiting each wheel on its own would give every wheel a different
scale, and the wheels would no longer describe one rigid motion (the slaves' drive axes
would stop meeting at the ICR and the wheels would scrub). Every module's ground velocity is
linear in the twist, so scaling the twist's change by one factor s changes every wheel
consistently and the command stays one rigid twist.

Why in base_link: in base_link module i moves with v_i = B_i @ nu, nu = (v_x, v_y, omega),
B_i = [[1, 0, -b_i], [0, 1, a_i]], a map that does not depend on the heading. Holding the
previous body twist therefore holds every wheel speed exactly. The same u_tilde in odom at
a new heading would not: with omega != 0 the wheel speeds change by up to omega^2*|p_i|*dt
from the turn alone, which at 1 rad/s on the paper's robot is 0.35 of the 20 rad/s^2 limit.
"""

import cmath
import math
from typing import Sequence

import numpy as np

from swerve_icr_ros.core.controller import desaturation_scale
from swerve_icr_ros.core.kinematics import as_complex, rigid_point_velocities, SwerveGeometry
from swerve_icr_ros.core.se2 import wrap_angle


def body_twist_from_u_tilde(u_tilde: Sequence[float], theta: float) -> tuple:
    """Return the body twist (v_x, v_y, omega) = (R(theta)^T (x_dot, y_dot), omega)."""
    v = complex(u_tilde[0], u_tilde[1]) * cmath.exp(-1j * theta)
    return (v.real, v.imag, float(u_tilde[2]))


def u_tilde_from_body_twist(body_twist: Sequence[float], theta: float) -> np.ndarray:
    """Return u_tilde = (R(theta) (v_x, v_y), omega), the state velocity in odom."""
    v = complex(body_twist[0], body_twist[1]) * cmath.exp(1j * theta)
    return np.array([v.real, v.imag, float(body_twist[2])])


def _first_crossing(c: complex, d: complex, level: float) -> float:
    """
    Return the smallest s > 0 with |c + s d| = level, or inf if there is none.

    |c + s d|^2 = |d|^2 s^2 + 2 Re(conj(c) d) s + |c|^2: a quadratic in s.
    """
    qa = abs(d) ** 2
    if qa == 0.0:
        return math.inf
    qb = (c.conjugate() * d).real
    qc = abs(c) ** 2 - level * level
    disc = qb * qb - qa * qc
    if disc < 0.0:
        return math.inf
    root = math.sqrt(disc)
    # Stable pair of roots: s1 = (-qb - root) / qa and s2 = qc / (qa * s1).
    q = -qb - root if qb >= 0.0 else -qb + root
    roots = [q / qa] + ([qc / q] if q != 0.0 else [])
    positive = [s for s in roots if s > 0.0]
    return min(positive) if positive else math.inf


def change_scale(wheel_velocities: Sequence[complex], wheel_changes: Sequence[complex],
                 max_speed_change: float) -> float:
    """
    Return the largest s in [0, 1] that keeps every wheel's speed within the bound on [0, s].

    Wheel i moves at c_i (now) and would move at c_i + d_i (desired), as complex ground
    velocities in m/s. Along c_i + s d_i its speed |c_i + s d_i| is convex in s; s stops at
    the first s where any |c_i + s d_i| leaves [|c_i| - beta, |c_i| + beta], beta =
    ``max_speed_change``. Every speed between the two commands then stays within beta of
    the previous one, so a reversal slows through zero instead of jumping: only speed
    magnitudes count (a steer flip is no change) but they count all the way.
    """
    scale = 1.0
    for c, d in zip(wheel_velocities, wheel_changes):
        speed = abs(c)
        scale = min(scale, _first_crossing(c, d, speed + max_speed_change))
        if speed > max_speed_change:
            scale = min(scale, _first_crossing(c, d, speed - max_speed_change))
    return max(0.0, scale)


def wheel_directions(geometry: SwerveGeometry, theta: float,
                     u_tilde: Sequence[float]) -> np.ndarray:
    """
    Return the angle in base_link of every module's velocity for u_tilde at heading theta.

    atan2 of m_dot_i, less theta (eq. 12), wrapped; NaN for a module that would not move
    (at the ICR). For a trajectory at rest, u_tilde = its direction_at(t) gives where each
    steer must point before the drives start.
    """
    velocities = rigid_point_velocities(as_complex(geometry.positions).tolist(), theta,
                                        complex(u_tilde[0], u_tilde[1]), u_tilde[2])
    scale = max(abs(v) for v in velocities)
    return np.array([wrap_angle(cmath.phase(v) - theta) if abs(v) > 1e-12 * scale
                     else math.nan for v in velocities])


class ChassisAccelerationLimiter:
    """
    Keep |psi_i| <= Psi_max and |d|psi_i|/dt| <= a_max while the command stays one twist.

    ``limit`` takes the desired u_tilde (state velocity in odom, as the controller law
    gives it), desaturates it uniformly (eq. 24), then moves the body twist from the
    previous command towards it by the largest factor s in [0, 1] for which no wheel
    speed |psi_i| changes by more than a_max * dt (:func:`change_scale`):
    nu = nu_prev + s (nu_desired - nu_prev). The limiter remembers what it returned;
    :meth:`reset` is for the safety stops that are immediate (odometry lost, disable).
    """

    def __init__(self, geometry: SwerveGeometry, max_wheel_acceleration: float):
        """Start at rest; ``max_wheel_acceleration`` in rad/s^2 (inf = no limit)."""
        if not max_wheel_acceleration > 0.0:
            raise ValueError(f'max_wheel_acceleration must be > 0 rad/s^2, '
                             f'got {max_wheel_acceleration}')
        self.geometry = geometry
        self.max_wheel_acceleration = float(max_wheel_acceleration)
        self._points = as_complex(geometry.positions).tolist()
        self.body_twist = (0.0, 0.0, 0.0)
        self.last_scale = 1.0

    def reset(self, u_tilde: Sequence[float] = (0.0, 0.0, 0.0), theta: float = 0.0) -> None:
        """Take ``u_tilde`` at heading ``theta`` as the last command (default: at rest)."""
        self.body_twist = body_twist_from_u_tilde(u_tilde, theta)
        self.last_scale = 1.0

    def wheel_velocities(self, body_twist: Sequence[float]) -> list:
        """Return every module's ground velocity in base_link, complex, m/s (eq. 3-8)."""
        return rigid_point_velocities(self._points, 0.0, complex(body_twist[0], body_twist[1]),
                                      body_twist[2])

    def wheel_speeds(self, body_twist: Sequence[float]) -> np.ndarray:
        """Return |psi_i| = |v_i| / r of every module for a body twist, rad/s (eq. 11)."""
        radius = self.geometry.wheel_radius
        return np.array([abs(v) / radius for v in self.wheel_velocities(body_twist)])

    def desaturate(self, u_tilde: Sequence[float], theta: float) -> tuple:
        """
        Return (u_tilde * k, k) with k = min(1, r Psi_max / max_i |m_dot_i|) (eq. 24).

        Uniform, so the direction of u_tilde and the ICR stay put (core's
        :func:`desaturation_scale` on the rigid body's fastest wheel).
        """
        velocities = rigid_point_velocities(self._points, theta,
                                            complex(u_tilde[0], u_tilde[1]), u_tilde[2])
        k = desaturation_scale(max(abs(v) for v in velocities),
                               self.geometry.max_ground_speed)
        return np.array([k * float(v) for v in u_tilde]), k

    def limit(self, desired_u_tilde: Sequence[float], theta: float, dt: float) -> np.ndarray:
        """
        Return the u_tilde to command now, at heading ``theta``, ``dt`` s after the last one.

        dt <= 0 (a repeated stamp) repeats the last command. The result is desaturated,
        within a_max * dt of the last command at every wheel, and remembered.
        """
        if not all(math.isfinite(float(v)) for v in desired_u_tilde):
            raise ValueError(f'desired u_tilde must be finite, got {list(desired_u_tilde)}')
        if not math.isfinite(dt):
            raise ValueError(f'dt must be finite, got {dt}')
        desired, _ = self.desaturate(desired_u_tilde, theta)
        target = body_twist_from_u_tilde(desired, theta)
        previous = self.body_twist
        change = tuple(t - p for t, p in zip(target, previous))
        if dt <= 0.0:
            scale = 0.0
        else:
            beta = self.max_wheel_acceleration * dt * self.geometry.wheel_radius
            now = self.wheel_velocities(previous)
            # B_i is linear: the wheels' change is B_i @ change, the rigid body without v_ref.
            wheel_changes = self.wheel_velocities(change)
            scale = change_scale(now, wheel_changes, beta)
        self.body_twist = tuple(p + scale * c for p, c in zip(previous, change))
        self.last_scale = scale
        return u_tilde_from_body_twist(self.body_twist, theta)
