"""Numpy views of the library's kinematics, for tests that check whole arrays at once."""

from typing import Sequence

import numpy as np

from swerve_icr_ros.core.kinematics import (as_complex, as_xy, rigid_point_velocities,
                                            wheel_commands)


def rigid_body_module_velocities(positions: np.ndarray, theta: float,
                                 twist: Sequence[float]) -> np.ndarray:
    """Return the (n, 2) module velocities in odom for the odom twist (x_dot, y_dot, omega)."""
    return as_xy(np.array(rigid_point_velocities(as_complex(positions), theta,
                                                 complex(twist[0], twist[1]), twist[2])))


def slave_velocities(positions: np.ndarray, master: int, theta: float,
                     u: Sequence[float]) -> np.ndarray:
    """Return the (n, 2) module velocities from the master input u (eq. 5-8 about the master)."""
    points = as_complex(positions)
    return as_xy(np.array(rigid_point_velocities(points - points[master], theta,
                                                 complex(u[0], u[1]), u[2])))


def wheel_speeds_and_angles(module_velocities: np.ndarray, theta: float,
                            wheel_radius: float) -> tuple:
    """Return eq. 11-12 for (n, 2) module velocities, as two arrays."""
    speeds, angles = wheel_commands(as_complex(module_velocities).tolist(), theta,
                                    wheel_radius)
    return np.array(speeds), np.array(angles)
