"""
Time-optimal reference along a polyline in state space, by the phase-plane method.

Waypoints q_0..q_n in (x, y, theta); segment k is the straight state-space line
q(s) = q_k + s * delta_k, s in [0, 1], delta_k = q_{k+1} - q_k with the heading part
wrapped (the line the paper's closed loop moves along, eq. 22). Along it module i moves at
m_dot_i = s_dot * w_i(s), w_i(s) = (dx + i dy) + i dtheta e^(i theta(s)) p_i (eq. 3-8 in
complex form), so with c_i(s) = |w_i(s)| / r:

    psi_i = s_dot c_i(s)     and     d psi_i / dt = s_ddot c_i(s) + s_dot^2 c_i'(s).

The limits |psi_i| <= Psi_max, |d psi_i/dt| <= a_max and a base_link speed cap become, with
x = s_dot^2 on a grid of s: a velocity-limit curve x <= X(s) and an acceleration interval
s_ddot in [max_i (-a - x c_i')/c_i, min_i (a - x c_i')/c_i] (empty above the pairwise
curve, which joins X). A forward pass accelerates as hard as allowed from rest, a backward
pass decelerates into rest, and the profile is the forward pass run under the backward one
(the smaller of the two, joined by a step that itself keeps the bounds). Between grid points
s_ddot is constant, so x is linear in s and the time of each step is 2h/(v_j + v_{j+1}).

The profile rests where two segments meet with a different direction: across such a
corner the velocity of every wheel jumps in direction, which the steers cannot follow at
speed. Consecutive segments with the same direction are one line and do not stop.
Caveat: the bounds hold at both ends of every grid step, and between them to O(h^2): below
a relative 1e-4 at the default 500 samples per line in the tests, which sample the
trajectory finely and compute the wheels themselves.
"""

import math
from typing import Optional, Sequence

import numpy as np

from swerve_icr_ros.core.kinematics import as_complex, SwerveGeometry
from swerve_icr_ros.core.se2 import wrap_angle
from swerve_icr_ros.motion.trajectory import Trajectory

#: Two segments whose unit directions differ by less than this are one line (no stop).
SAME_DIRECTION = 1e-9


def state_segments(waypoints: Sequence[Sequence[float]]) -> list:
    """
    Return the state-space lines (q_start, delta) through ``waypoints``, merged where straight.

    Heading differences are wrapped, so each line turns the short way; zero-length steps
    are dropped and consecutive steps in the same direction join into one line.
    """
    points = np.asarray(waypoints, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 1:
        raise ValueError(f'waypoints must be a list of (x, y, theta), got shape {points.shape}')
    if not np.all(np.isfinite(points)):
        raise ValueError('waypoints must be finite')
    segments = []
    start = points[0].copy()
    start[2] = wrap_angle(float(start[2]))
    for target in points[1:]:
        delta = target - start
        delta[2] = wrap_angle(float(delta[2]))
        norm = float(np.linalg.norm(delta))
        if norm == 0.0:
            continue
        if segments:
            q0, previous = segments[-1]
            if np.linalg.norm(previous / np.linalg.norm(previous) - delta / norm) < SAME_DIRECTION:
                segments[-1] = (q0, previous + delta)
                start = start + delta
                continue
        segments.append((start.copy(), delta))
        start = start + delta
    return segments


class TimeOptimalPlanner:
    """
    Plan the fastest rest-to-rest reference along state-space lines under the wheel limits.

    ``max_wheel_acceleration`` (rad/s^2, None = unlimited) bounds every |d psi_i/dt|;
    ``Psi_max`` comes from the geometry; ``path_speed`` (m/s, None = no cap) bounds the
    base_link linear speed; ``samples`` is the grid size per line.
    """

    def __init__(self, geometry: SwerveGeometry, max_wheel_acceleration: Optional[float],
                 path_speed: Optional[float] = None, samples: int = 500):
        """Keep the limits; validate them."""
        if max_wheel_acceleration is not None and not max_wheel_acceleration > 0.0:
            raise ValueError(f'max_wheel_acceleration must be > 0 rad/s^2 or None, '
                             f'got {max_wheel_acceleration}')
        if path_speed is not None and not (math.isfinite(path_speed) and path_speed > 0.0):
            raise ValueError(f'path_speed must be > 0 m/s or None, got {path_speed}')
        if samples < 2:
            raise ValueError(f'samples must be >= 2, got {samples}')
        self.geometry = geometry
        self.max_wheel_acceleration = (None if max_wheel_acceleration is None
                                       or math.isinf(max_wheel_acceleration)
                                       else float(max_wheel_acceleration))
        self.path_speed = path_speed
        self.samples = int(samples)
        self._points = as_complex(geometry.positions)

    def plan(self, waypoints: Sequence[Sequence[float]]) -> Trajectory:
        """Return the time-optimal :class:`Trajectory` through ``waypoints`` (state space)."""
        points = np.asarray(waypoints, dtype=float)
        segments = state_segments(points)
        start = points[0].copy()
        start[2] = wrap_angle(float(start[2]))
        profiles = [self.line_profile(q0, delta) for q0, delta in segments]
        return Trajectory(start, segments, [p[0] for p in profiles], [p[1] for p in profiles])

    def plan_goal(self, start: Sequence[float], goal: Sequence[float]) -> Trajectory:
        """Return the time-optimal :class:`Trajectory` on the straight line start -> goal."""
        return self.plan([list(start), list(goal)])

    def speed_factors(self, q0: np.ndarray, delta: np.ndarray, s: np.ndarray) -> tuple:
        """
        Return c_i(s) and c_i'(s), wheel rad per unit s and its s-derivative, shape (len(s), n).

        w_i = D + i dtheta e^(i theta(s)) p_i, w_i' = -dtheta^2 e^(i theta(s)) p_i,
        c_i = |w_i| / r and c_i' = Re(conj(w_i) w_i') / (|w_i| r) (0 where w_i = 0).
        """
        turn = np.exp(1j * (q0[2] + s * delta[2]))[:, None] * self._points[None, :]
        w = complex(delta[0], delta[1]) + 1j * delta[2] * turn
        dw = -delta[2] ** 2 * turn
        speed = np.abs(w)
        radius = self.geometry.wheel_radius
        with np.errstate(invalid='ignore', divide='ignore'):
            slope = np.where(speed > 0.0, (np.conj(w) * dw).real / speed, 0.0)
        return speed / radius, slope / radius

    def velocity_limit(self, q0: np.ndarray, delta: np.ndarray, s: np.ndarray) -> tuple:
        """Return (X, c, c'): the velocity-limit curve x = s_dot^2 <= X(s) and the factors."""
        c, cp = self.speed_factors(q0, delta, s)
        fastest = np.max(c, axis=1)
        with np.errstate(divide='ignore', over='ignore'):   # a line that barely moves: inf
            limit = np.where(fastest > 0.0, (self.geometry.max_wheel_speed / fastest) ** 2,
                             np.inf)
        limit = _below_chords(limit, s)
        linear = math.hypot(delta[0], delta[1])
        if self.path_speed is not None and linear * 1e150 > self.path_speed:
            # (a line that barely moves base_link, a turn on the spot, has no linear cap)
            limit = np.minimum(limit, (self.path_speed / linear) ** 2)
        a = self.max_wheel_acceleration
        if a is not None:
            limit = np.minimum(limit, _acceleration_limit(a, c, cp))
        return limit, c, cp

    def line_profile(self, q0: np.ndarray, delta: np.ndarray) -> tuple:
        """Return (s grid, x = s_dot^2 on it) of the time-optimal rest-to-rest profile."""
        s = line_grid(self.samples)
        limit, c, cp = self.velocity_limit(q0, delta, s)
        limit[0] = limit[-1] = 0.0
        a = self.max_wheel_acceleration
        if a is None:
            return s, limit
        with np.errstate(divide='ignore', invalid='ignore'):
            reach = np.where(c > 0.0, a / c, np.inf)         # a / c_i
            bend = np.where(c > 0.0, cp / c, 0.0)            # c_i' / c_i
        two_h = 2.0 * np.diff(s)
        # Backward first, then forward under it: where the forward pass meets the backward
        # curve, the step joining them is checked at both ends with the x it really has.
        backward = _forward_pass(limit[::-1], reach[::-1], -bend[::-1], two_h[::-1])[::-1]
        return s, _forward_pass(np.minimum(limit, backward), reach, bend, two_h)


def line_grid(samples: int, refinement: int = 12) -> np.ndarray:
    """
    Return the s grid of a line: ``samples`` equal steps, the end steps split finer.

    The first and last step are halved again and again (``refinement`` times), so that the
    short ramps out of and into rest are resolved (at 2 in/s the wheels reach speed within
    0.7 mm of a 2 m lane).
    """
    h = 1.0 / samples
    ends = h * 0.5 ** np.arange(refinement, 0, -1)
    return np.concatenate(([0.0], ends, np.linspace(h, 1.0 - h, samples - 1),
                           1.0 - ends[::-1], [1.0]))


def _below_chords(limit: np.ndarray, s: np.ndarray) -> np.ndarray:
    """
    Lower a velocity-limit curve so that the profile stays under it between grid points.

    x is linear in s on each step; where X is convex the chord lies above X by up to
    h^2 X'' / 8, so X_j is lowered by that, with X'' the largest second divided difference
    at j and its neighbours.
    """
    h = np.diff(s)
    with np.errstate(invalid='ignore'):
        slope = np.diff(limit) / h
        curvature = 2.0 * np.diff(slope) / (h[:-1] + h[1:])
    bent = np.concatenate(([0.0], np.where(np.isfinite(curvature),
                                           np.maximum(curvature, 0.0), 0.0), [0.0]))
    # A point at a kink (where another wheel becomes the fastest) has a neighbour's chord.
    bent = np.maximum(bent, np.maximum(np.roll(bent, 1), np.roll(bent, -1)))
    step = np.concatenate(([h[0]], np.maximum(h[:-1], h[1:]), [h[-1]]))
    return np.maximum(limit - bent * step ** 2 / 8.0, 0.0)


def _acceleration_limit(a: float, c: np.ndarray, cp: np.ndarray) -> np.ndarray:
    """
    Return the largest x at each s for which some s_ddot meets every wheel's bound.

    The interval of wheel i is [(-a - x c_i')/c_i, (a - x c_i')/c_i]; wheels i and k agree
    while a/c_i + a/c_k >= x (c_i'/c_i - c_k'/c_k), a bound on x where the bracket is > 0.
    A wheel passing through zero speed (c_i -> 0) gives x <= a/|c_i'| this way.
    """
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        reach = np.where(c > 0.0, a / c, np.inf)
        bend = np.where(c > 0.0, cp / c, 0.0)
        gap = bend[:, :, None] - bend[:, None, :]
        room = reach[:, :, None] + reach[:, None, :]
        bound = np.where(gap > 0.0, room / gap, np.inf)
    return np.min(bound.reshape(len(c), -1), axis=1)


def _forward_pass(limit: np.ndarray, reach: np.ndarray, bend: np.ndarray,
                  two_h: np.ndarray) -> np.ndarray:
    """
    Integrate x' = 2 s_ddot with the largest s_ddot every wheel allows, keeping x <= X.

    reach = a/c_i and bend = c_i'/c_i per grid point. Wheel i allows s_ddot <= reach -
    x bend at the step's start, and at its end, where x_{j+1} = x_j + 2h s_ddot,
    s_ddot <= (reach' - x_j bend') / (1 + 2h bend'): the bound holds at both ends of every
    step, so between them it is off by O(h^2) only. The lower bounds are the same lines
    mirrored (s_ddot >= -reach - x bend), so a step can start from x_j only while every
    upper line stays above every lower one (:func:`_step_limit`), and x_j is capped there.
    Run on reversed arrays with the sign of
    c' flipped it is the backward pass: decelerating into rest is accelerating out of it in
    reversed time.
    """
    with np.errstate(divide='ignore', invalid='ignore'):
        denominator = 1.0 + two_h[:, None] * bend[1:]
        usable = denominator > 0.0
        end_reach = np.where(usable, reach[1:] / denominator, np.inf)
        end_bend = np.where(usable, bend[1:] / denominator, 0.0)
    lines = np.concatenate((np.stack((reach[:-1], bend[:-1]), axis=-1),
                            np.stack((end_reach, end_bend), axis=-1)), axis=1)
    limit = limit.copy()
    limit[:-1] = np.minimum(limit[:-1], _step_limit(lines))
    if not np.any(lines[:, :, 1]):
        # No wheel speed changes along the line (no turn): the acceleration is the same at
        # every x, and x_j = min over k <= j of X_k + (S_j - S_k), S the summed 2h s_ddot.
        reached = np.concatenate(([0.0], np.cumsum(two_h * np.min(lines[:, :, 0], axis=1))))
        return reached + np.minimum.accumulate(limit - reached)
    return _integrate(limit, *_envelopes(lines, limit[:-1]), two_h)


def _step_limit(lines: np.ndarray) -> np.ndarray:
    """
    Return per step the largest x_j from which some s_ddot meets every line both ways.

    reach_k - x bend_k >= -reach_m - x bend_m for every pair of lines k, m: a bound
    x <= (reach_k + reach_m) / (bend_k - bend_m) wherever bend_k > bend_m.
    """
    reach, bend = lines[:, :, 0], lines[:, :, 1]
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        gap = bend[:, :, None] - bend[:, None, :]
        bound = np.where(gap > 0.0, (reach[:, :, None] + reach[:, None, :]) / gap, np.inf)
    return np.min(bound.reshape(len(lines), -1), axis=1)


def _envelopes(lines: np.ndarray, caps: np.ndarray) -> tuple:
    """
    Return, per step, the two lines (reach, bend) that bound s_ddot on 0 <= x <= X_j.

    The bound min over lines of (reach - x bend) is concave in x. With A the lowest line at
    x = 0 and B at x = X_j, it is min(A, B) unless a third line dips below both where they
    cross; for those rare steps every line is kept (the dict of exceptions).
    """
    reach, bend = lines[:, :, 0], lines[:, :, 1]
    rows = np.arange(len(lines))
    caps = np.where(np.isfinite(caps), caps, 0.0)
    a = np.argmin(reach, axis=1)
    b = np.argmin(reach - caps[:, None] * bend, axis=1)
    ra, ba, rb, bb = reach[rows, a], bend[rows, a], reach[rows, b], bend[rows, b]
    with np.errstate(divide='ignore', invalid='ignore'):
        cross = np.where(ba != bb, (ra - rb) / (ba - bb), 0.0)
    cross = np.clip(np.nan_to_num(cross), 0.0, caps)
    lowest = np.minimum(ra - cross * ba, rb - cross * bb)
    with np.errstate(invalid='ignore'):
        below = np.any(reach - cross[:, None] * bend < lowest[:, None], axis=1)
    exceptions = {int(j): lines[j].tolist() for j in np.flatnonzero(below)}
    return ra.tolist(), ba.tolist(), rb.tolist(), bb.tolist(), exceptions


def _integrate(limit, ra, ba, rb, bb, exceptions, two_h) -> np.ndarray:
    """Step x_{j+1} = min(X_{j+1}, x_j + 2h s_ddot_j) with s_ddot_j the step's bound at x_j."""
    x = [0.0] * len(limit)
    caps = limit.tolist()
    steps = two_h.tolist()
    current = 0.0
    for j in range(len(caps) - 1):
        if j in exceptions:
            acceleration = min(r - current * b for r, b in exceptions[j])
        else:
            acceleration = min(ra[j] - current * ba[j], rb[j] - current * bb[j])
        current = min(caps[j + 1], max(0.0, current + steps[j] * acceleration))
        x[j + 1] = current
    return np.array(x)
