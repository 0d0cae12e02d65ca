"""
ICR-based master-slave kinematics of a swerve robot (the paper's section 3).

Notation (docs/design.md §2.1): the state x = (x, y, theta) is base_link in odom; module i
sits at p_i = (a_i, b_i) in base_link; R(theta) is the rotation and J the quarter turn
(:mod:`swerve_icr_ros.core.se2`). The master module m is the one whose ground velocity is
commanded; every other module is a slave that follows from the rigid body.

Any number (two or more) and placement of modules and any master module are allowed; the
paper's robot is the special case of four modules on the corners of a 1 m square.
"""

import cmath
from dataclasses import dataclass
import functools
import math
from typing import Optional, Sequence

import numpy as np

from swerve_icr_ros.core.parameters import check_ranges, parameter
from swerve_icr_ros.core.se2 import wrap_angle


@dataclass(frozen=True)
class SwerveGeometry:
    """
    Where the modules are and how fast their wheels may turn.

    ``positions`` is an (n, 2) array of module positions p_i in base_link (m);
    ``master`` is the index of the master module.
    """

    names: tuple
    positions: np.ndarray
    wheel_radius: float
    max_wheel_speed: float
    master: int = 0

    def __post_init__(self):
        """Validate, so that a bad parameter file fails at start with a clear message."""
        positions = np.asarray(self.positions, dtype=float)
        object.__setattr__(self, 'positions', positions)
        object.__setattr__(self, 'names', tuple(self.names))
        n = len(self.names)
        if n < 2:
            raise ValueError(f'a swerve robot needs two or more modules, got {n}')
        if len(set(self.names)) != n:
            raise ValueError(f'module names must be unique, got {list(self.names)}')
        if positions.shape != (n, 2):
            raise ValueError(f'need one (x, y) position per module: {n} names, '
                             f'positions of shape {positions.shape}')
        if not np.all(np.isfinite(positions)):
            raise ValueError('module positions must be finite numbers')
        if np.max(np.linalg.norm(positions - positions[0], axis=1)) < 1e-6:
            raise ValueError('the modules all sit at one point; the twist cannot be '
                             'observed from their wheels')
        if not (math.isfinite(self.wheel_radius) and self.wheel_radius > 0.0):
            raise ValueError(f'wheel_radius must be > 0 m, got {self.wheel_radius}')
        if not (math.isfinite(self.max_wheel_speed) and self.max_wheel_speed > 0.0):
            raise ValueError(f'max_wheel_speed must be > 0 rad/s, got {self.max_wheel_speed}')
        if not 0 <= self.master < n:
            raise ValueError(f'master index {self.master} is not a module (0..{n - 1})')

    @classmethod
    def from_lists(cls, names: Sequence[str], module_x: Sequence[float],
                   module_y: Sequence[float], wheel_radius: float, max_wheel_speed: float,
                   master_module: Optional[str] = None) -> 'SwerveGeometry':
        """Build from the parameter file's lists; the master is named, default the first."""
        if not (len(names) == len(module_x) == len(module_y)):
            raise ValueError(f'module_names, module_x and module_y must have one entry per '
                             f'module: got {len(names)}, {len(module_x)}, {len(module_y)}')
        names = list(names)
        if master_module in (None, ''):
            master = 0
        elif master_module in names:
            master = names.index(master_module)
        else:
            raise ValueError(f'master_module {master_module!r} is not one of {names}')
        return cls(tuple(names), np.column_stack([module_x, module_y]), float(wheel_radius),
                   float(max_wheel_speed), master)

    @classmethod
    def paper_robot(cls) -> 'SwerveGeometry':
        """Return the paper's robot: W = L = 1 m, r = 0.1 m, Psi_max = 10 rad/s, master m1."""
        return GeometryConfig().geometry()

    @functools.cached_property
    def points_from_master(self) -> tuple:
        """Return p_i - p_m for every module as complex numbers (base_link, m)."""
        points = as_complex(self.positions).tolist()
        return tuple(p - points[self.master] for p in points)

    @property
    def module_count(self) -> int:
        """Return the number of modules n."""
        return len(self.names)

    @property
    def max_ground_speed(self) -> float:
        """Return r * Psi_max, the fastest a wheel may roll over the floor (eq. 24), in m/s."""
        return self.wheel_radius * self.max_wheel_speed

    def steer_joint(self, i: int) -> str:
        """Return the steer joint name of module i (the contract's ``<module>_steer_joint``)."""
        return f'{self.names[i]}_steer_joint'

    def drive_joint(self, i: int) -> str:
        """Return the drive joint name of module i (the contract's ``<module>_drive_joint``)."""
        return f'{self.names[i]}_drive_joint'


@dataclass(frozen=True)
class GeometryConfig:
    """
    The robot's geometry as every node reads it (the parameter file's shared section).

    The defaults are the paper's robot: four modules on the corners of a 1 m square
    (the paper's m1..m4 in REP-103 base_link, x forward, y left), r = 0.1 m,
    Psi_max = 10 rad/s, master m1 = ``rear_left``.
    """

    module_names: tuple = parameter(
        ('rear_left', 'front_left', 'front_right', 'rear_right'),
        'module names in config order; joints are <name>_steer_joint and <name>_drive_joint')
    module_x: tuple = parameter((-0.5, 0.5, 0.5, -0.5),
                                'module x positions in base_link (forward)', unit='m',
                                low=-100.0, high=100.0)
    module_y: tuple = parameter((0.5, 0.5, -0.5, -0.5),
                                'module y positions in base_link (left)', unit='m',
                                low=-100.0, high=100.0)
    wheel_radius: float = parameter(0.1, 'wheel radius r', unit='m', low=1e-4, high=10.0)
    max_wheel_speed: float = parameter(10.0, 'Psi_max, the wheel speed limit (eq. 24)',
                                       unit='rad/s', low=1e-3, high=1e4)
    master_module: str = parameter('rear_left',
                                   'the master module, whose ground velocity is controlled')

    def __post_init__(self):
        """Check the ranges; :meth:`geometry` checks that the lists fit together."""
        check_ranges(self)

    def geometry(self) -> SwerveGeometry:
        """Return the validated :class:`SwerveGeometry` (ValueError naming the problem)."""
        return SwerveGeometry.from_lists(list(self.module_names), list(self.module_x),
                                         list(self.module_y), self.wheel_radius,
                                         self.max_wheel_speed, self.master_module)


def as_complex(xy: np.ndarray) -> np.ndarray:
    """Return (n, 2) points or vectors (x, y) as the complex numbers x + iy, shape (n,)."""
    xy = np.asarray(xy, dtype=float)
    return xy[:, 0] + 1j * xy[:, 1]


def as_xy(z: np.ndarray) -> np.ndarray:
    """Return complex numbers x + iy as an (n, 2) array of (x, y)."""
    return np.column_stack((z.real, z.imag))


def rigid_point_velocities(points: Sequence[complex], theta: float,
                           reference_velocity: complex, omega: float) -> list:
    """
    Velocity in odom of points fixed at ``points`` (complex, base_link, about a reference).

    v_i = v_ref + omega * J @ R(theta) @ p_i (eq. 3-8). With the plane as the complex
    numbers, R(theta) p = e^(i theta) p and J v = i v, so v_i = v_ref + i omega e^(i theta) p_i:
    one multiplication per point. About base_link's origin this is the rigid body of
    eq. 3-8; about the master it gives the slaves of eq. 5-8. Plain Python numbers: for a
    handful of modules this is ten times faster than numpy's per-call overhead.
    """
    turn = 1j * omega * cmath.exp(1j * theta)
    return [reference_velocity + turn * p for p in points]


def g_column(master_position: np.ndarray, theta: float) -> tuple:
    """
    Return (g_x, g_y) = -J @ R(theta) @ p_m, the top of G's third column (eq. 14).

    For the paper's master p_m = (-W/2, L/2) this is
    (-W/2 sin(theta) + L/2 cos(theta), W/2 cos(theta) + L/2 sin(theta)).
    """
    a, b = float(master_position[0]), float(master_position[1])
    c, s = math.cos(theta), math.sin(theta)
    # -J @ (R @ p) with R @ p = (c*a - s*b, s*a + c*b) and J @ (v_x, v_y) = (-v_y, v_x).
    return (s * a + c * b, s * b - c * a)


def g_matrix(master_position: np.ndarray, theta: float) -> np.ndarray:
    """
    Return G(theta) of x_dot = G @ u, with u = (m_dot_mx, m_dot_my, omega) (eq. 14, 20).

    G = [[1, 0, g_x], [0, 1, g_y], [0, 0, 1]]; det G = 1 for every theta.
    """
    gx, gy = g_column(master_position, theta)
    return np.array([[1.0, 0.0, gx], [0.0, 1.0, gy], [0.0, 0.0, 1.0]])


def g_inverse(master_position: np.ndarray, theta: float) -> np.ndarray:
    """Return G(theta)^-1 in closed form (eq. 21): [[1, 0, -g_x], [0, 1, -g_y], [0, 0, 1]]."""
    gx, gy = g_column(master_position, theta)
    return np.array([[1.0, 0.0, -gx], [0.0, 1.0, -gy], [0.0, 0.0, 1.0]])


def master_input_from_twist(master_position: np.ndarray, theta: float,
                            twist: Sequence[float]) -> np.ndarray:
    """
    Return u = G^-1 @ x_dot = (x_dot - g_x*omega, y_dot - g_y*omega, omega) (eq. 9-10, 21).

    The master wheel's ground velocity and the turn rate that produce the odom twist.
    """
    gx, gy = g_column(master_position, theta)
    x_dot, y_dot, omega = twist
    return np.array([x_dot - gx * omega, y_dot - gy * omega, omega])


def wheel_commands(module_velocities: Sequence[complex], theta: float,
                   wheel_radius: float) -> tuple:
    """
    Return the drive speeds psi_i (rad/s, >= 0) and steer angles phi_i (rad, base_link).

    ``module_velocities`` are complex, x + iy in odom. psi_i = |m_dot_i| / r (eq. 11) and
    phi_i = atan2(m_dot_iy, m_dot_ix) - theta wrapped to (-pi, pi] (eq. 12), as two lists.
    A wheel with zero speed gets angle wrap(-theta); callers hold its last angle instead
    (:class:`SteerAngleOptimizer`).
    """
    speeds = [abs(v) / wheel_radius for v in module_velocities]
    angles = [wrap_angle(cmath.phase(v) - theta) for v in module_velocities]
    return speeds, angles


def instantaneous_center_of_rotation(x: float, y: float, twist: Sequence[float],
                                     min_omega: float = 1e-9) -> Optional[tuple]:
    """
    Return the ICR (x - y_dot/omega, y + x_dot/omega) in odom (eq. 1), or None.

    None when |omega| < ``min_omega``: pure translation, the ICR is at infinity (the
    master-slave model itself has no singularity there).
    """
    x_dot, y_dot, omega = twist
    if abs(omega) < min_omega:
        return None
    return (x - y_dot / omega, y + x_dot / omega)


class ForwardKinematics:
    """
    The chassis twist from measured wheels: least squares over the rigid-body model.

    In base_link each wheel's ground velocity is v_i = (v_x - omega*b_i, v_y + omega*a_i),
    i.e. v_i = A_i @ (v_x, v_y, omega) with A_i = [[1, 0, -b_i], [0, 1, a_i]]. Stacking the
    modules gives A (2n x 3); the twist is pinv(A) @ v and the RMS of the residual
    A @ twist - v is the scrub: zero when the wheels agree with one rigid motion.
    """

    def __init__(self, geometry: SwerveGeometry):
        """
        Precompute pinv(A) for the geometry (rank 3 whenever two modules differ).

        Column j of A is the rigid body (:func:`rigid_point_velocities`, theta = 0) for the
        unit twist e_j, so the model inverted here is the one the controller commands.
        """
        points = as_complex(geometry.positions).tolist()
        columns = [rigid_point_velocities(points, 0.0, reference, omega)
                   for reference, omega in ((1.0 + 0j, 0.0), (1j, 0.0), (0j, 1.0))]
        rows = np.array([[c.real for c in column] for column in columns]
                        + [[c.imag for c in column] for column in columns])  # (6, n)
        n = geometry.module_count
        rows = rows.reshape(2, 3, n).transpose(2, 0, 1).reshape(2 * n, 3)
        self._a = rows
        self._a_pinv = np.linalg.pinv(rows)
        self._radius = geometry.wheel_radius

    def wheel_ground_vectors(self, wheel_values: Sequence[float],
                             steer_angles: Sequence[float]) -> np.ndarray:
        """
        Return r*w_i*(cos phi_i, sin phi_i) stacked as (2n,): v_i in base_link.

        ``wheel_values`` are signed wheel rates (rad/s) or wheel angle increments (rad).
        """
        w = np.asarray(wheel_values, dtype=float) * self._radius
        phi = np.asarray(steer_angles, dtype=float)
        v = np.empty(2 * len(w))
        v[0::2] = w * np.cos(phi)
        v[1::2] = w * np.sin(phi)
        return v

    def body_twist(self, wheel_speeds: Sequence[float],
                   steer_angles: Sequence[float]) -> tuple:
        """Return ((v_x, v_y, omega) in base_link, scrub RMS in m/s) from measured wheels."""
        v = self.wheel_ground_vectors(wheel_speeds, steer_angles)
        twist = self._a_pinv @ v
        residual = self._a @ twist - v
        return twist, float(np.sqrt(np.mean(residual * residual)))


class SteerAngleOptimizer:
    """
    Steer flip with hysteresis, decided once for the whole robot, and zero-speed hold.

    A wheel may point along phi with speed +psi or along phi + pi with speed -psi; both give
    the same ground velocity. The robot keeps one sense (forward or reversed) for every
    module, so modules never split directions, and changes it only when that shortens the
    largest steer travel by more than ``hysteresis`` rad; for one module this is the classic
    flip at 90 degrees plus half the hysteresis. A module slower than ``hold_speed`` keeps
    its last angle (its angle is meaningless at zero speed and would otherwise chatter) and
    takes no part in the decision.
    """

    def __init__(self, module_count: int, hysteresis: float = 0.1, hold_speed: float = 1e-3,
                 initial_angles: Optional[Sequence[float]] = None):
        """Start forward, with every wheel at ``initial_angles`` (default straight ahead)."""
        if hysteresis < 0.0 or hold_speed < 0.0:
            raise ValueError('hysteresis and hold_speed must be >= 0')
        self.hysteresis = hysteresis
        self.hold_speed = hold_speed
        self.reversed = False
        self._last = [0.0] * module_count
        if initial_angles is not None:
            self.reset(initial_angles)

    @property
    def last_angles(self) -> np.ndarray:
        """Return the steer angles last commanded (rad, base_link)."""
        return np.array(self._last)

    def reset(self, angles: Sequence[float]) -> None:
        """Take ``angles`` as where the wheels are (for example measured at start)."""
        self._last = [wrap_angle(float(a)) for a in angles]

    def optimize(self, speeds: Sequence[float], angles: Sequence[float]) -> tuple:
        """Return (signed drive speeds, steer angles) as arrays, for speeds >= 0 along angles."""
        self.reversed, self._last = self._decide(speeds, angles)
        sign = -1.0 if self.reversed else 1.0
        return np.array([sign * float(v) for v in speeds]), np.array(self._last)

    def preview(self, speeds: Sequence[float], angles: Sequence[float]) -> np.ndarray:
        """Return the steer angles :meth:`optimize` would command, without committing."""
        return np.array(self._decide(speeds, angles)[1])

    def _decide(self, speeds: Sequence[float], angles: Sequence[float]) -> tuple:
        """Return (reversed, steer angles): the robot-wide flip with hysteresis, and hold."""
        last = self._last
        reversed_ = self.reversed
        moving = [float(v) >= self.hold_speed for v in speeds]
        # |wrap(d)| is the forward travel; turning the other way round needs pi - |wrap(d)|.
        travel = [abs(wrap_angle(float(a) - b))
                  for a, b, m in zip(angles, last, moving) if m]
        if travel:
            forward_travel, reverse_travel = max(travel), math.pi - min(travel)
            current, other = ((reverse_travel, forward_travel) if reversed_
                              else (forward_travel, reverse_travel))
            if other < current - self.hysteresis:
                reversed_ = not reversed_
        turn = math.pi if reversed_ else 0.0
        return reversed_, [wrap_angle(float(a) + turn) if m else b
                           for a, b, m in zip(angles, last, moving)]
