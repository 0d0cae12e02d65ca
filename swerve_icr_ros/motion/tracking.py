"""
Following a planned reference: feed-forward plus the paper's feedback (eq. 21-23).

With a reference x_r(t) and its velocity x_r_dot(t), the law
u_tilde = x_r_dot + k_p (x_r - x) (heading error wrapped), u = G^-1 u_tilde (eq. 21)
gives x_dot = u_tilde (eq. 22), so the error e = x_r - x obeys e_dot = -k_p e: the same
first-order decay as the paper's law, about a moving reference instead of a fixed goal.
With x_r fixed at the goal and x_r_dot = 0 it is eq. 23 exactly.
"""

from dataclasses import dataclass
import math
from typing import Optional, Sequence

import numpy as np

from swerve_icr_ros.core.controller import pose_error
from swerve_icr_ros.core.kinematics import master_input_from_twist, SwerveGeometry
from swerve_icr_ros.core.se2 import Pose2D, wrap_angle
from swerve_icr_ros.motion.limits import u_tilde_from_body_twist
from swerve_icr_ros.motion.trajectory import Trajectory


def tracking_u_tilde(reference: Sequence[float], reference_velocity: Sequence[float],
                     pose: Pose2D, kp: float) -> np.ndarray:
    """Return u_tilde = x_r_dot + k_p (x_r - x), heading part of x_r - x wrapped."""
    error = pose_error(Pose2D(*(float(v) for v in reference)), pose)
    return np.asarray(reference_velocity, dtype=float) + kp * error


def master_input(geometry: SwerveGeometry, u_tilde: Sequence[float],
                 theta: float) -> np.ndarray:
    """Return u = G(theta)^-1 u_tilde = (m_dot_mx, m_dot_my, omega) of the master (eq. 21)."""
    return master_input_from_twist(geometry.positions[geometry.master], theta, u_tilde)


@dataclass(frozen=True)
class BodyTwistCommand:
    """
    A velocity command in base_link (REP-103, cmd_vel): v_x, v_y in m/s, omega in rad/s.

    A constant body twist is a circle about a point fixed to the robot; in odom it is
    u_tilde = (R(theta) (v_x, v_y), omega), which changes with the heading, so convert
    every cycle at the current heading.
    """

    vx: float
    vy: float
    omega: float

    def __post_init__(self):
        """Reject a twist that is not finite (NaN or inf would reach the wheels)."""
        for name in ('vx', 'vy', 'omega'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f'cmd_vel {name} must be a finite number, got {value}')

    def u_tilde(self, theta: float) -> np.ndarray:
        """Return the state velocity (x_dot, y_dot, theta_dot) in odom at heading theta."""
        return u_tilde_from_body_twist((self.vx, self.vy, self.omega), theta)


@dataclass(frozen=True)
class TrackingStep:
    """
    One cycle of :class:`ReferenceTracker`: the command and the reference it answers.

    ``reference`` is where the robot should be now (the planned state, or with a drive lag
    the state the lagging robot reaches under the feed-forward); ``planned`` the planned
    state itself; ``error`` = reference - pose, heading wrapped.
    """

    u_tilde: np.ndarray
    reference: np.ndarray
    reference_velocity: np.ndarray
    error: np.ndarray
    time: float
    finished: bool
    planned: np.ndarray


class ReferenceTracker:
    """
    Track a :class:`Trajectory` on a clock advanced by the odometry's header stamps.

    The reference time advances by (stamp - last stamp) * ``rate`` per cycle, never by the
    wall clock, so lockstep or faster-than-real-time simulation moves exactly as real time
    does. ``rate`` in [0, 1] is for steer alignment: passing the last cycle's alignment
    scale makes the reference wait while the steers turn (at the start and at corners)
    instead of running away from a robot that cannot follow yet. The rate given at one
    update holds until the next.

    The feed-forward is the reference's mean velocity over the coming period (the last
    stamp interval; at the first cycle, none: the reference starts one interval later): a
    command held until the next odometry
    then moves the robot as far as the reference moves, and the sampled error obeys
    e_{k+1} = (1 - k_p dt) e_k exactly (the Euler step of e_dot = -k_p e) while the
    period is constant, instead of lagging by about dt/2 of the reference's motion.

    ``drive_lag`` tau (s): drives that follow their command as a first-order lag do not
    end where the plan ends at the time it ends: after a deceleration at the limit they
    roll on by about a tau^2 / 2 (10 mm of wheel travel at 20 rad/s^2, r = 0.1 m and
    tau = 0.1 s). The feedback then compares the pose with the state x_e a lagging robot
    reaches under the feed-forward alone, v_e' = (u_ff - v_e) / tau, x_e' = v_e, integrated
    exactly for each held command; a robot that lags as modelled has no error to correct,
    and x_e approaches the plan's end without passing it. tau = 0 is the plan itself.
    """

    def __init__(self, trajectory: Trajectory, kp: float, drive_lag: float = 0.0):
        """Start at reference time 0; the first :meth:`update` fixes the clock's origin."""
        if not (math.isfinite(kp) and kp > 0.0):
            raise ValueError(f'kp must be a finite number > 0 (1/s), got {kp}')
        if not (math.isfinite(drive_lag) and drive_lag >= 0.0):
            raise ValueError(f'drive_lag must be a finite number >= 0 (s), got {drive_lag}')
        self.trajectory = trajectory
        self.kp = float(kp)
        self.drive_lag = float(drive_lag)
        self.time = 0.0
        self.period: Optional[float] = None
        self._last_stamp = None
        self._expected = np.array(trajectory.start, dtype=float)
        self._expected_velocity = np.zeros(3)
        self._feedforward = np.zeros(3)
        self._rate = 1.0

    @property
    def finished(self) -> bool:
        """Return True once the reference has reached its end (it then stays there)."""
        return self.time >= self.trajectory.duration

    def _advance_expected(self, dt: float) -> None:
        """Move x_e, v_e over dt under the held feed-forward (exact first-order lag)."""
        u, v, tau = self._feedforward, self._expected_velocity, self.drive_lag
        decay = math.exp(-dt / tau)
        self._expected = self._expected + u * dt + (v - u) * tau * (1.0 - decay)
        self._expected_velocity = u + (v - u) * decay

    def update(self, pose: Pose2D, stamp: float, rate: float = 1.0) -> TrackingStep:
        """Advance to ``stamp`` (s) and return the feed-forward plus feedback command."""
        if not pose.is_finite():
            raise ValueError(f'pose must be finite, got {pose}')
        if not (math.isfinite(stamp) and math.isfinite(rate)):
            raise ValueError(f'stamp and rate must be finite, got {stamp}, {rate}')
        rate = min(1.0, max(0.0, rate))
        if self._last_stamp is not None and stamp > self._last_stamp:
            # The interval just ended ran at the rate its feed-forward was computed with,
            # so the feed-forward adds up to exactly the reference's displacement.
            self.period = stamp - self._last_stamp
            self.time = min(self.time + self.period * self._rate, self.trajectory.duration)
            if self.drive_lag > 0.0:
                self._advance_expected(self.period)
        if self._last_stamp is None or stamp > self._last_stamp:
            self._last_stamp = stamp
        planned, velocity = self.trajectory.sample(self.time)
        if self.period is None:
            # No period known to feed forward over: the reference waits one interval.
            velocity, rate = np.zeros(3), 0.0
        else:
            # The command is held until the next odometry, one period on: feed forward the
            # reference's mean velocity over that period, so the held command moves the
            # robot exactly as far as the reference goes.
            ahead, _ = self.trajectory.sample(min(self.time + self.period * rate,
                                                  self.trajectory.duration))
            velocity = np.append(ahead[:2] - planned[:2],
                                 wrap_angle(float(ahead[2] - planned[2]))) / self.period
        self._feedforward = velocity
        self._rate = rate
        reference = self._expected.copy() if self.drive_lag > 0.0 else planned
        error = pose_error(Pose2D(*reference.tolist()), pose)
        return TrackingStep(velocity + self.kp * error, reference, velocity, error,
                            self.time, self.finished, planned)
