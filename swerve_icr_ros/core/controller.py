"""
The paper's feedback-linearization pose controller with a master and slaves (section 4).

x_dot = G(theta) @ u (eq. 20); the law u = G^-1 @ u_tilde (eq. 21) with
u_tilde = k_p * (x_d - x) (eq. 23) cancels the nonlinearity and leaves x_dot = u_tilde
(eq. 22): every state decays with time constant tau = 1/k_p, no overshoot, no
steady-state error. What a real robot adds: the heading error wrapped, runtime uniform
desaturation, steer-alignment scaling, a robot-wide steer flip and goal tolerances.
"""

from dataclasses import dataclass, field
import enum
import math
from typing import Optional, Sequence

import numpy as np

from swerve_icr_ros.core.kinematics import (
    as_complex, instantaneous_center_of_rotation, master_input_from_twist,
    rigid_point_velocities, SteerAngleOptimizer, SwerveGeometry, wheel_commands)
from swerve_icr_ros.core.parameters import check_ranges, parameter
from swerve_icr_ros.core.se2 import Pose2D, wrap_angle


def pose_error(goal: Pose2D, pose: Pose2D) -> np.ndarray:
    """
    Return e = x_d - x with the heading part wrapped to (-pi, pi] (eq. 23).

    Wrapping makes the robot turn the short way: a goal at +179 deg from -179 deg is a
    2 deg turn, not 358 deg.
    """
    return np.array([goal.x - pose.x, goal.y - pose.y,
                     float(wrap_angle(goal.theta - pose.theta))])


def desaturation_scale(fastest_ground_speed: float, max_ground_speed: float) -> float:
    """
    Return s = min(1, r*Psi_max / max_i |m_dot_i|), the uniform scale that meets eq. 24.

    ``fastest_ground_speed`` is max_i |m_dot_i| in m/s. All module velocities are linear in
    u_tilde at a fixed theta, so scaling u_tilde by s scales every wheel by s: the direction
    of u_tilde, the state path and the ICR stay put.
    """
    if fastest_ground_speed <= max_ground_speed:
        return 1.0
    return max_ground_speed / fastest_ground_speed


def steer_alignment_scale(commanded_angles: np.ndarray, measured_angles: np.ndarray,
                          moving: np.ndarray) -> float:
    """
    Return min over moving modules of max(0, cos(phi_cmd - phi_measured)).

    A wheel at an angle error e rolls only cos(e) of its speed along the commanded direction
    and scrubs the rest sideways; slowing every wheel by the worst cos keeps the motion rigid
    and lets the steer motors (PG71, ~6 rad/s) catch up instead of dragging rubber.
    """
    if not np.any(moving):
        return 1.0
    error = wrap_angle(commanded_angles - measured_angles)[moving]
    return float(max(0.0, np.min(np.cos(error))))


def paper_kp_bound(initial_error: Sequence[float], wheel_radius: float,
                   max_wheel_speed: float) -> float:
    """
    Return the paper's k_p bound, the lower of eq. 29 and eq. 30, for its W = L = 1 m robot.

    With d_i = |x_di - x_0i|:
    eq. 29: k_p <= sqrt((r Psi)^2 / (d1^2 + d2^2 + d3^2 + sqrt2 d1 d3 - sqrt2 d2 d3)),
    eq. 30: k_p <= sqrt((r Psi)^2 / ((0.5 d3 + d1)^2 + (0.5 d3 + d2)^2)).
    The constants 0.5 and sqrt(2) are the paper's square of side 1 m; for any other
    geometry use :func:`exact_kp_bound`.
    """
    d1, d2, d3 = (abs(float(v)) for v in initial_error)
    limit = (wheel_radius * max_wheel_speed) ** 2
    eq29 = d1 * d1 + d2 * d2 + d3 * d3 + math.sqrt(2.0) * d1 * d3 - math.sqrt(2.0) * d2 * d3
    eq30 = (0.5 * d3 + d1) ** 2 + (0.5 * d3 + d2) ** 2
    bounds = [math.sqrt(limit / h) for h in (eq29, eq30) if h > 0.0]
    return min(bounds) if bounds else math.inf


def _peak_wheel_speed_per_gain(geometry: SwerveGeometry, goal_theta: float,
                               e0: np.ndarray, s: np.ndarray) -> np.ndarray:
    """
    Return max_i s*|A_i(theta(s)) @ e0| for each s, theta(s) = theta_d - e0_theta*s.

    A_i(theta) @ e0 is the rigid body of :func:`rigid_point_velocities` with the reference
    velocity (e0_x, e0_y) and turn rate e0_theta: the one rigid-body formula of the package.
    """
    points = as_complex(geometry.positions).tolist()
    reference = complex(e0[0], e0[1])
    peaks = [max(abs(v) for v in rigid_point_velocities(points, goal_theta - e0[2] * si,
                                                        reference, e0[2]))
             for si in np.atleast_1d(s)]
    return np.asarray(s) * np.array(peaks)


def exact_kp_bound(geometry: SwerveGeometry, start: Pose2D, goal: Pose2D) -> float:
    """
    Return the largest k_p for which no wheel exceeds Psi_max on the way (docs/design.md §2.10).

    Along the closed loop e(t) = e0*s with s = exp(-k_p t) in (0, 1] and
    theta = theta_d - e0_theta*s, so |m_dot_i| = k_p * s * |A_i(theta) @ e0| with
    A_i(theta) @ u_tilde = (u_tilde_x, u_tilde_y) + u_tilde_theta * J @ R(theta) @ p_i, and
    k_p,max = r*Psi_max / max over s and i of s*|A_i(theta_d - e0_theta*s) @ e0|.
    The 1-D maximization is a dense grid refined by golden-section search.
    """
    e0 = pose_error(goal, start)
    if not np.any(e0):
        return math.inf
    s = np.linspace(0.0, 1.0, 2001)
    peaks = _peak_wheel_speed_per_gain(geometry, goal.theta, e0, s)
    k = int(np.argmax(peaks))
    lo, hi = s[max(k - 1, 0)], s[min(k + 1, len(s) - 1)]
    ratio = (math.sqrt(5.0) - 1.0) / 2.0

    def peak(v):
        return float(_peak_wheel_speed_per_gain(geometry, goal.theta, e0, np.array([v]))[0])

    for _ in range(60):
        m1, m2 = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        if peak(m1) < peak(m2):
            lo = m1
        else:
            hi = m2
    best = max(peaks[k], peak(0.5 * (lo + hi)))
    return geometry.max_ground_speed / best if best > 0.0 else math.inf


class ControllerState(enum.Enum):
    """What the controller is doing."""

    IDLE = 'idle'          # no goal yet: zero drive, steer held
    TRACKING = 'tracking'  # driving to the goal
    REACHED = 'reached'    # inside the goal tolerances: zero drive, steer held


@dataclass(frozen=True)
class ControllerConfig:
    """
    Gains and limits of :class:`MasterSlaveController`; all may change at run time.

    ``kp`` is used unless ``auto_gain``, which takes k_p per goal from
    :func:`exact_kp_bound`, capped at ``max_auto_kp``: the saturation bound
    r*Psi_max/|e0| grows without limit as the goal comes close, but the actuators lag (with
    the sim's 0.1 s drive lag the loop overshoots above 1/(4*0.1) = 2.5 1/s) and the loop is
    sampled. The goal counts as reached inside both tolerances and tracking resumes only
    outside twice them (hysteresis). ``desaturate``, ``hold_speed`` and ``flip_hysteresis``
    are the library's own settings, not ROS parameters.
    """

    kp: float = parameter(0.4714, 'k_p of u_tilde = k_p (x_d - x) (eq. 23); tau = 1/k_p',
                          unit='1/s', low=1e-3, high=100.0, read_only=False)
    auto_gain: bool = parameter(False, 'take k_p per goal from the exact saturation bound',
                                read_only=False)
    max_auto_kp: float = parameter(
        2.0, 'upper limit of the auto gain; the actuator lags make the loop ring above '
        'about 1/(4 x drive lag)', unit='1/s', low=1e-3, high=100.0, read_only=False)
    position_tolerance: float = parameter(0.005, 'goal reached within this distance',
                                          unit='m', low=0.0, high=10.0, read_only=False)
    yaw_tolerance: float = parameter(0.005, 'goal reached within this heading error',
                                     unit='rad', low=0.0, high=math.pi, read_only=False)
    steer_alignment: bool = parameter(
        True, 'slow the wheels while measured steer angles (joint_states) lag their commands',
        read_only=False)
    desaturate: bool = True
    hold_speed: float = 1e-3
    flip_hysteresis: float = 0.1

    def __post_init__(self):
        """Reject gains and tolerances that cannot drive a robot safely."""
        check_ranges(self)
        for name in ('hold_speed', 'flip_hysteresis'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name} must be a finite number >= 0, got {value}')


@dataclass(frozen=True)
class ControlOutput:
    """
    One cycle of the controller: the wheel commands and how they came about.

    ``drive_speeds`` are signed wheel rates (rad/s) and ``steer_angles`` rad in base_link,
    one per module in geometry order. ``u`` = (m_dot_mx, m_dot_my, omega) is the master
    input and ``u_tilde`` the linearized input after scaling; ``scale`` is the product of
    the ``desaturation`` and ``alignment`` scales; ``icr`` is in odom or None.
    """

    state: ControllerState
    drive_speeds: np.ndarray
    steer_angles: np.ndarray
    error: np.ndarray = field(default_factory=lambda: np.zeros(3))
    u: np.ndarray = field(default_factory=lambda: np.zeros(3))
    u_tilde: np.ndarray = field(default_factory=lambda: np.zeros(3))
    module_velocities: Optional[np.ndarray] = None
    kp: float = 0.0
    scale: float = 1.0
    icr: Optional[tuple] = None
    desaturation: float = 1.0
    alignment: float = 1.0


class MasterSlaveController:
    """The master-slave feedback-linearization controller, free of ROS."""

    def __init__(self, geometry: SwerveGeometry, config: ControllerConfig = ControllerConfig()):
        """Start idle with every wheel straight ahead."""
        self.geometry = geometry
        self.config = config
        self.goal: Optional[Pose2D] = None
        self.kp = config.kp
        self.state = ControllerState.IDLE
        self.steering = SteerAngleOptimizer(geometry.module_count, config.flip_hysteresis,
                                            config.hold_speed)

    def set_goal(self, goal: Pose2D, pose: Pose2D) -> float:
        """
        Drive to ``goal`` from ``pose`` (a new goal mid-motion starts from where we are).

        Returns the k_p in use for this goal. Raises ValueError for a non-finite goal.
        """
        if not goal.is_finite():
            raise ValueError(f'goal must be finite, got {goal}')
        self.goal = goal
        self.kp = self.config.kp
        if self.config.auto_gain and pose.is_finite():
            bound = exact_kp_bound(self.geometry, pose, goal)
            if math.isfinite(bound):
                self.kp = min(bound, self.config.max_auto_kp)
        self.state = ControllerState.TRACKING
        return self.kp

    def clear_goal(self) -> None:
        """Forget the goal: the robot stops and holds its steer angles."""
        self.goal = None
        self.state = ControllerState.IDLE

    def hold(self) -> ControlOutput:
        """Return zero drive speeds with every steer angle held at its last command."""
        n = self.geometry.module_count
        return ControlOutput(self.state, np.zeros(n), self.steering.last_angles.copy(),
                             kp=self.kp)

    def goal_reached(self, error: np.ndarray) -> bool:
        """Apply the tolerances, with a factor-two hysteresis once reached."""
        factor = 2.0 if self.state is ControllerState.REACHED else 1.0
        return (math.hypot(error[0], error[1]) <= factor * self.config.position_tolerance
                and abs(error[2]) <= factor * self.config.yaw_tolerance)

    def control_input(self, pose: Pose2D) -> tuple:
        """
        Return (state, error x_d - x, u_tilde = k_p (x_d - x)) at ``pose`` (eq. 23).

        Inside the goal tolerances (with hysteresis) the state is REACHED and u_tilde zero;
        without a goal IDLE and zero.
        """
        if not pose.is_finite():
            raise ValueError(f'pose must be finite, got {pose}')
        if self.goal is None:
            return ControllerState.IDLE, np.zeros(3), (0.0, 0.0, 0.0)
        error = pose_error(self.goal, pose)
        if self.goal_reached(error):
            self.state = ControllerState.REACHED
            return self.state, error, (0.0, 0.0, 0.0)
        self.state = ControllerState.TRACKING
        kp = self.kp
        return self.state, error, (kp * error[0], kp * error[1], kp * error[2])   # eq. 23

    def update(self, pose: Pose2D,
               measured_steer_angles: Optional[Sequence[float]] = None) -> ControlOutput:
        """
        Run one control cycle of the paper's law at ``pose``: eq. 21-23, 5-8, 11-12.

        With ``measured_steer_angles`` the command is also slowed while wheels are far from
        their angles (:func:`steer_alignment_scale`).
        """
        state, error, u_tilde = self.control_input(pose)
        if state is not ControllerState.TRACKING:
            out = self.hold()
            return ControlOutput(state, out.drive_speeds, out.steer_angles, error=error,
                                 kp=self.kp)
        return self.wheels(pose, u_tilde, measured_steer_angles, error)

    def wheels(self, pose: Pose2D, u_tilde: Sequence[float],
               measured_steer_angles: Optional[Sequence[float]] = None,
               error: Optional[np.ndarray] = None,
               state: ControllerState = ControllerState.TRACKING) -> ControlOutput:
        """
        Turn a state velocity u_tilde into wheel commands: eq. 21, 5-8, 11-12 and eq. 24.

        u = G^-1 u_tilde gives the master, the rigid body about it the slaves, and each
        wheel's speed and angle follow; then the uniform desaturation (eq. 24), the
        robot-wide steer flip, the zero-speed hold and, with measured angles, the steer
        alignment scale.
        """
        geometry = self.geometry
        u_tilde = tuple(float(v) for v in u_tilde)
        u = master_input_from_twist(geometry.positions[geometry.master], pose.theta,
                                    u_tilde)                                 # eq. 21
        velocities = rigid_point_velocities(geometry.points_from_master, pose.theta,
                                            complex(u[0], u[1]), u[2])       # eq. 5-8
        speeds, angles = wheel_commands(velocities, pose.theta,
                                        geometry.wheel_radius)               # eq. 11-12
        desaturation = alignment = 1.0
        if self.config.desaturate:
            desaturation = desaturation_scale(max(speeds) * geometry.wheel_radius,
                                              geometry.max_ground_speed)     # eq. 24
        speeds = [v * desaturation for v in speeds]
        drive, steer = self.steering.optimize(speeds, angles)
        if measured_steer_angles is not None:
            moving = np.array(speeds) >= self.config.hold_speed
            alignment = steer_alignment_scale(steer, np.asarray(measured_steer_angles), moving)
            drive = drive * alignment
        scale = desaturation * alignment
        u_tilde = tuple(v * scale for v in u_tilde)
        return ControlOutput(
            state, drive, steer, error=np.zeros(3) if error is None else error,
            u=u * scale, u_tilde=np.array(u_tilde),
            module_velocities=np.array([(v.real * scale, v.imag * scale) for v in velocities]),
            kp=self.kp, scale=scale,
            icr=instantaneous_center_of_rotation(pose.x, pose.y, u_tilde),
            desaturation=desaturation, alignment=alignment)
