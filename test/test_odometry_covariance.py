"""
Tests of the odometry covariance against hand derivations for the paper's robot.

Paper robot: modules at (+-0.5, +-0.5), r = 0.1 m. Its forward-kinematics matrix A (rows
[1, 0, -b_i] and [0, 1, a_i]) has A^T A = diag(4, 4, 2): the sums of a_i and b_i vanish and
the sum of a_i^2 + b_i^2 is 2. Every expected value below is derived from that by hand.
"""

import math

from hypothesis import given, settings
import numpy as np
import pytest

from strategies import geometries
from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.odometry import covariance_6x6, WheelOdometry
from swerve_icr_ros.core.se2 import Pose2D

PAPER = SwerveGeometry.paper_robot()
R = 0.1


def positive_definite(matrix) -> bool:
    """Return True for a symmetric matrix with all eigenvalues > 0."""
    return np.allclose(matrix, matrix.T) and np.linalg.eigvalsh(matrix).min() > 0.0


def test_twist_covariance_driving_straight_by_hand():
    """
    Wheels at 0 rad, 5 rad/s: rolling noise k_r = (r sigma_psi)^2 on both axes of each wheel.

    Steer noise adds k_x = (r psi sigma_phi)^2 across (along y). By hand:
    (A^T A)^-1 A^T S A (A^T A)^-1 = diag(k_r/4, k_r/4 + k_x/4, k_r/2 + k_x/4).
    """
    odometry = WheelOdometry(PAPER, wheel_rate_noise=0.01, steer_angle_noise=0.005)
    odometry.update([0.0] * 4, [0.0] * 4, [5.0] * 4)
    k_r = (R * 0.01) ** 2
    k_x = (R * 5.0 * 0.005) ** 2
    assert odometry.scrub == pytest.approx(0.0, abs=1e-15)
    assert odometry.twist_covariance == pytest.approx(
        np.diag([k_r / 4, k_r / 4 + k_x / 4, k_r / 2 + k_x / 4]), abs=1e-18)


def test_scrub_enters_as_the_residual_variance_by_hand():
    """
    Rates (5, 5, 5, 6) at 0 rad: by hand the fit is v_x = 0.525 m/s, omega = 0.025 rad/s.

    Residuals: x rows (0.0125, 0.0125, 0.0375, -0.0625), y rows +-0.0125 (four), so
    RSS = 0.00625 and s^2 = RSS / (8 - 3) = 0.00125; with no steer noise the covariance
    is (k_r + s^2) diag(1/4, 1/4, 1/2).
    """
    odometry = WheelOdometry(PAPER, wheel_rate_noise=0.01, steer_angle_noise=0.0)
    odometry.update([0.0] * 4, [0.0] * 4, [5.0, 5.0, 5.0, 6.0])
    assert odometry.body_twist == pytest.approx([0.525, 0.0, 0.025])
    assert odometry.scrub == pytest.approx(math.sqrt(0.00625 / 8))
    variance = (R * 0.01) ** 2 + 0.00125
    assert odometry.twist_covariance == pytest.approx(
        np.diag([variance / 4, variance / 4, variance / 2]), rel=1e-9)


def test_twist_covariance_grows_with_noise_and_scrub():
    """More wheel-rate noise, steer noise or scrub: a larger covariance (Loewner order)."""
    def covariance(rate_noise, steer_noise, rates):
        odometry = WheelOdometry(PAPER, wheel_rate_noise=rate_noise,
                                 steer_angle_noise=steer_noise)
        odometry.update([0.4, 0.4, 0.4, 0.4], [0.0] * 4, rates)
        return odometry.twist_covariance
    base = covariance(0.01, 0.005, [4.0] * 4)
    for larger in (covariance(0.02, 0.005, [4.0] * 4), covariance(0.01, 0.01, [4.0] * 4),
                   covariance(0.01, 0.005, [4.0, 4.0, 4.5, 4.0])):
        assert np.linalg.eigvalsh(larger - base).min() > -1e-18
        assert np.trace(larger) > np.trace(base)


@settings(max_examples=40, deadline=None)
@given(geometries())
def test_twist_covariance_is_positive_definite_at_rest(geometry):
    """Any geometry, wheels at rest: (r sigma_psi)^2 (A^T A)^-1, positive definite."""
    odometry = WheelOdometry(geometry, wheel_rate_noise=0.01)
    n = geometry.module_count
    odometry.update([0.0] * n, [0.0] * n, [0.0] * n)
    assert positive_definite(odometry.twist_covariance)


@pytest.mark.parametrize('steps', [10, 100, 1000])
def test_pose_covariance_driving_straight_by_hand(steps):
    """
    D = 2 m forward in ``steps`` equal steps d = D / steps, each wheel slip^2 * d per axis.

    Per step the displacement covariance is slip^2 d diag(1/4, 1/4, 1/2). x and yaw add up
    as random walks: var x = slip^2 D / 4, var yaw = slip^2 D / 2 at any step size. y also
    picks up the yaw error times each step: with q = slip^2 d / 2,
    var y = slip^2 D / 4 + d^2 q * sum of k^2 for k < steps.
    """
    slip = 0.02
    odometry = WheelOdometry(PAPER, slip_noise=slip)
    wheel_step = 2.0 / steps / R   # rad per step for d = D / steps
    for k in range(steps + 1):
        odometry.update([0.0] * 4, [k * wheel_step] * 4, [1.0] * 4)
    d = 2.0 / steps
    assert (odometry.pose.x, odometry.pose.y) == pytest.approx((2.0, 0.0))
    sigma = odometry.pose_covariance
    assert sigma[0, 0] == pytest.approx(slip ** 2 * 2.0 / 4)
    assert sigma[2, 2] == pytest.approx(slip ** 2 * 2.0 / 2)
    q = slip ** 2 * d / 2
    sum_k2 = (steps - 1) * steps * (2 * steps - 1) / 6
    assert sigma[1, 1] == pytest.approx(slip ** 2 * 2.0 / 4 + d * d * q * sum_k2)
    assert positive_definite(sigma)


def test_pose_covariance_starts_at_zero_and_reset_clears_it():
    """A known start has no uncertainty; after a turn in place it is positive definite."""
    odometry = WheelOdometry(PAPER, Pose2D(1.0, 2.0, 0.5))
    assert not odometry.pose_covariance.any()
    # Turning in place: each wheel perpendicular to its position, atan2(a, -b).
    steer = [math.atan2(a, -b) for a, b in PAPER.positions]
    for k in range(50):
        odometry.update(steer, [0.1 * k] * 4, [5.0] * 4)
    assert positive_definite(odometry.pose_covariance)
    odometry.reset(Pose2D(0.0, 0.0, 0.0))
    assert not odometry.pose_covariance.any()


def test_covariance_6x6_places_x_y_yaw():
    """Row-major 36 over (x, y, z, roll, pitch, yaw): the 3x3 at rows/columns 0, 1, 5."""
    c = np.arange(1.0, 10.0).reshape(3, 3)
    flat = covariance_6x6(c, unobserved=1e6)
    full = np.array(flat).reshape(6, 6)
    assert len(flat) == 36 and all(isinstance(v, float) for v in flat)
    assert full[0, 0] == 1.0 and full[0, 1] == 2.0 and full[0, 5] == 3.0
    assert full[5, 0] == 7.0 and full[5, 5] == 9.0 and full[1, 5] == 6.0
    assert full[2, 2] == full[3, 3] == full[4, 4] == 1e6
    assert not np.delete(np.delete(full, [0, 1, 5], 0), [0, 1, 5], 1)[
        ~np.eye(3, dtype=bool)].any()


def test_negative_noise_is_refused():
    """A standard deviation below zero is a configuration mistake."""
    with pytest.raises(ValueError):
        WheelOdometry(PAPER, slip_noise=-0.1)
