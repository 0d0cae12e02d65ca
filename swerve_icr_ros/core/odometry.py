"""
Wheel odometry: the pose from measured wheel angles and steer angles (no ROS).

The same code serves the simulated and the real hardware node, so that both publish the
odometry a real robot would, with the covariance a fuser (robot_localization) needs.

Covariance model. The forward kinematics is the least-squares fit t = P v of the chassis
twist t = (v_x, v_y, omega) to the wheels' ground velocities v (2n, base_link), with
P = pinv(A) = (A^T A)^-1 A^T (:class:`ForwardKinematics`). If v has covariance S, the fit
has covariance P S P^T. Per module, in its wheel frame (along the wheel, across it):

- along: (r sigma_psi)^2, the wheel-rate noise sigma_psi (rad/s) of the encoder;
- across: (r sigma_psi)^2 + (r psi_i sigma_phi)^2: a sideways slip floor as large as the
  rolling noise, plus the steer-angle noise sigma_phi (rad) turning the rolling speed
  r psi_i sideways;
- both: s^2, the scrub: the fit's residual variance RSS / (2n - 3), i.e. what the wheels
  disagree about beyond one rigid motion, taken as extra isotropic noise.

So ``twist_covariance`` = P S P^T; with no scrub and no steer noise it is
(r sigma_psi)^2 (A^T A)^-1, positive definite for any geometry of two or more modules.

The pose integrates the displacement fit delta = P d of the wheel displacements d
(r times each wheel-angle change, along the steer angle). A wheel that rolled |d_i| m gets
isotropic variance slip^2 |d_i| (a random walk: the error std grows with the square root of
the distance rolled, whatever the sample rate) plus that step's scrub s_d^2. Each step
propagates Sigma <- F Sigma F^T + G (P S_d P^T) G^T, with F, G the Jacobians of
x' = x + R(theta) (dx, dy), theta' = theta + dtheta. So ``pose_covariance`` is zero at a
known start and grows with the distance travelled and the scrub.

Caveats: the noises are taken independent from module to module and from step to step
(a miscalibrated wheel radius or steer offset is a bias, which no covariance captures);
the pose Jacobians are those of a straight step (the pose itself integrates the exact arc),
right to first order in the step.
"""

from typing import Optional, Sequence

import numpy as np

from swerve_icr_ros.core.kinematics import ForwardKinematics, SwerveGeometry
from swerve_icr_ros.core.se2 import integrate_body_twist, Pose2D

#: Where x, y and yaw (or v_x, v_y and omega) sit in ROS's 6x6 covariance (x y z roll pitch yaw).
PLANAR_INDICES = (0, 1, 5)


def covariance_6x6(covariance: np.ndarray, unobserved: float = 0.0) -> list:
    """
    Return a 3x3 covariance over (x, y, yaw) as ROS's row-major 36 list over (x..yaw).

    The same for a twist's (v_x, v_y, omega). z, roll and pitch (and their rates) are held
    at zero by the planar model: their variance is ``unobserved`` (0 = known exactly; a
    consumer that needs a full-rank matrix can pass a large value such as 1e6).
    """
    full = np.zeros((6, 6))
    for k in (2, 3, 4):
        full[k, k] = unobserved
    full[np.ix_(PLANAR_INDICES, PLANAR_INDICES)] = covariance
    return [float(v) for v in full.ravel()]


class WheelOdometry:
    """
    Integrates wheel displacements into a pose, and wheel rates into a twist.

    Each cycle the change of every wheel angle, times r along the module's steer angle, is
    a displacement; the least-squares rigid displacement of the chassis (forward
    kinematics) is integrated exactly on SE(2). Integrating positions rather than rates
    loses nothing between samples, as in WPILib's odometry. :attr:`twist_covariance` and
    :attr:`pose_covariance` follow the model in the module docstring.
    """

    def __init__(self, geometry: SwerveGeometry, pose: Pose2D = Pose2D(0.0, 0.0, 0.0), *,
                 wheel_rate_noise: float = 0.01, steer_angle_noise: float = 0.005,
                 slip_noise: float = 0.01):
        """
        Start at ``pose``; the first :meth:`update` only takes the wheel angles.

        Noise: ``wheel_rate_noise`` sigma_psi (rad/s, std of a measured wheel rate),
        ``steer_angle_noise`` sigma_phi (rad, std of a measured steer angle),
        ``slip_noise`` (m per sqrt(m): std of a wheel's travelled distance after 1 m).
        """
        if min(wheel_rate_noise, steer_angle_noise, slip_noise) < 0.0:
            raise ValueError('odometry noise standard deviations must be >= 0')
        self.kinematics = ForwardKinematics(geometry)
        self.pose = pose
        self.body_twist = np.zeros(3)
        self.scrub = 0.0
        self.pose_covariance = np.zeros((3, 3))
        self.wheel_rate_noise = wheel_rate_noise
        self.steer_angle_noise = steer_angle_noise
        self.slip_noise = slip_noise
        self._radius = geometry.wheel_radius
        self._modules = geometry.module_count
        # The fit's matrices (the forward kinematics owns A); read, never changed.
        self._pinv = self.kinematics._a_pinv
        self._last_wheel_angles: Optional[np.ndarray] = None
        n = geometry.module_count
        self.twist_covariance = self._twist_covariance(np.zeros(n), np.zeros(n), 0.0)

    def reset(self, pose: Pose2D) -> None:
        """Set the pose, known exactly; the next update starts integrating from here."""
        self.pose = pose
        self.pose_covariance = np.zeros((3, 3))
        self._last_wheel_angles = None

    def update(self, steer_angles: Sequence[float], wheel_angles: Sequence[float],
               wheel_rates: Sequence[float]) -> Pose2D:
        """
        Advance the pose by what the wheels turned since the last call, and return it.

        The twist (base_link, from ``wheel_rates``) and its scrub RMS (m/s) are kept in
        :attr:`body_twist` and :attr:`scrub`, their covariances in :attr:`twist_covariance`
        and :attr:`pose_covariance`.
        """
        wheel_angles = np.asarray(wheel_angles, dtype=float)
        steer = np.asarray(steer_angles, dtype=float)
        rates = np.asarray(wheel_rates, dtype=float)
        self.body_twist, self.scrub = self.kinematics.body_twist(rates, steer)
        self.twist_covariance = self._twist_covariance(steer, rates, self.scrub)
        if self._last_wheel_angles is not None:
            turned = wheel_angles - self._last_wheel_angles
            delta, step_scrub = self.kinematics.body_twist(turned, steer)
            self._propagate(delta, self._displacement_covariance(turned, step_scrub))
            self.pose = integrate_body_twist(self.pose, delta[0], delta[1], delta[2], 1.0)
        self._last_wheel_angles = wheel_angles
        return self.pose

    def _residual_variance(self, scrub_rms: float) -> float:
        """Return RSS / (2n - 3) from the residual's RMS over 2n components."""
        components = 2 * self._modules
        return scrub_rms * scrub_rms * components / (components - 3)

    def _twist_covariance(self, steer: np.ndarray, rates: np.ndarray,
                          scrub_rms: float) -> np.ndarray:
        """Return P S P^T for the wheel-rate, steer-angle and scrub noise of the docstring."""
        rolling = (self._radius * self.wheel_rate_noise) ** 2
        across = (self._radius * rates * self.steer_angle_noise) ** 2   # per module
        floor = rolling + self._residual_variance(scrub_rms)
        # (cos, sin) of each steer angle: the across-wheel direction is (-sin, cos).
        c, s = np.cos(steer), np.sin(steer)
        covariance = np.eye(2 * self._modules) * floor
        for i in range(self._modules):
            block = across[i] * np.array([[s[i] * s[i], -s[i] * c[i]],
                                          [-s[i] * c[i], c[i] * c[i]]])
            covariance[2 * i:2 * i + 2, 2 * i:2 * i + 2] += block
        return self._pinv @ covariance @ self._pinv.T

    def _displacement_covariance(self, turned: np.ndarray, step_scrub: float) -> np.ndarray:
        """Return P S_d P^T: slip^2 |d_i| per wheel plus the step's scrub, isotropic."""
        rolled = np.abs(turned) * self._radius
        per_component = np.repeat(self.slip_noise ** 2 * rolled, 2)
        per_component += self._residual_variance(step_scrub)
        return (self._pinv * per_component) @ self._pinv.T

    def _propagate(self, delta: np.ndarray, delta_covariance: np.ndarray) -> None:
        """Sigma <- F Sigma F^T + G Sigma_delta G^T at the pose before the step."""
        c, s = np.cos(self.pose.theta), np.sin(self.pose.theta)
        dx, dy = delta[0], delta[1]
        f = np.array([[1.0, 0.0, -s * dx - c * dy],
                      [0.0, 1.0, c * dx - s * dy],
                      [0.0, 0.0, 1.0]])
        g = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self.pose_covariance = (f @ self.pose_covariance @ f.T
                                + g @ delta_covariance @ g.T)
