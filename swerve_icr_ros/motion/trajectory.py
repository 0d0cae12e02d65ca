"""
A planned reference: the state q_r(t) and its velocity q_r_dot(t) along state-space lines.

Each line k is q(s) = q_k + s * delta_k with s in [0, 1]; its profile is x_j = s_dot^2 on a
grid s_j of step h, with s_ddot constant between grid points. On step j, from s_j at speed
v_j = sqrt(x_j), the step lasts 2h / (v_j + v_{j+1}) and
s(tau) = s_j + v_j tau + s_ddot_j tau^2 / 2, s_dot(tau) = v_j + s_ddot_j tau,
s_ddot_j = (x_{j+1} - x_j) / (2h): exact for that profile, so sampling adds no error.
"""

import bisect
from typing import Sequence

import numpy as np

from swerve_icr_ros.core.se2 import wrap_angle


class Trajectory:
    """
    The reference of a goal or path: ``duration`` s from ``start`` to ``end``, at rest at both.

    ``sample(t)`` returns (q_r, q_r_dot) for one time (arrays of 3) or many (shape (m, 3));
    before 0 it is the start, after ``duration`` the end, at rest. ``corner_times`` are the
    times at which it rests between lines.
    """

    def __init__(self, start: Sequence[float], segments: Sequence[tuple],
                 grids: Sequence[np.ndarray], profiles: Sequence[np.ndarray]):
        """Build the step tables from each line's (q_k, delta_k), s grid and x = s_dot^2."""
        self.start = np.array(start, dtype=float)
        self._tables = None   # plain-Python copies of the step tables, made on first use
        self.segments = [(np.array(q0, dtype=float), np.array(d, dtype=float))
                         for q0, d in segments]
        times, s0, v0, acc, index, starts = [], [], [], [], [], []
        clock = 0.0
        for k, (s, x) in enumerate(zip(grids, profiles)):
            v = np.sqrt(np.maximum(x, 0.0))
            h = np.diff(s)
            with np.errstate(divide='ignore'):
                step = np.where(v[:-1] + v[1:] > 0.0, 2.0 * h / (v[:-1] + v[1:]), 0.0)
                acc.append(np.where(h > 0.0, (x[1:] - x[:-1]) / (2.0 * h), 0.0))
            starts.append(clock)
            times.append(clock + np.concatenate(([0.0], np.cumsum(step[:-1]))))
            clock += float(np.sum(step))
            s0.append(s[:-1])
            v0.append(v[:-1])
            index.append(np.full(len(h), k))
        self.duration = clock
        self.corner_times = tuple(starts[1:])
        if self.segments:
            q0, delta = self.segments[-1]
            self.end = q0 + delta
            self.end[2] = wrap_angle(float(self.end[2]))
            self._t = np.concatenate(times)
            self._s = np.concatenate(s0)
            self._v = np.concatenate(v0)
            self._a = np.concatenate(acc)
            self._k = np.concatenate(index)
            self._origin = np.array([q for q, _ in self.segments])
            self._delta = np.array([d for _, d in self.segments])
        else:
            self.end = self.start.copy()

    def _sample_one(self, t: float) -> tuple:
        """
        Return :meth:`sample` at one time, in plain Python numbers.

        The controller samples twice per odometry message: numpy's per-call overhead on
        three-element arrays costs ten times the arithmetic (the node's CPU, make bench).
        """
        if self._tables is None:
            self._tables = (self._t.tolist(), self._s.tolist(), self._v.tolist(),
                            self._a.tolist(), self._k.tolist())
        times, s0, v0, acc, lines = self._tables
        if t >= self.duration:
            return self.end.copy(), np.zeros(3)
        clipped = max(t, 0.0)
        j = min(max(bisect.bisect_right(times, clipped) - 1, 0), len(times) - 1)
        tau = clipped - times[j]
        s_dot = 0.0 if t <= 0.0 else max(v0[j] + acc[j] * tau, 0.0)
        s = min(max(s0[j] + (v0[j] + 0.5 * acc[j] * tau) * tau, 0.0), 1.0)
        origin, delta = self.segments[lines[j]]
        q = origin + s * delta
        q[2] = float(wrap_angle(q[2]))
        return q, s_dot * delta

    def direction_at(self, t: float) -> np.ndarray:
        """
        Return delta_k of the line the reference is on at ``t``, or is about to start.

        At rest (the start, a corner) this is the direction it will move in next: the
        steers can be pointed there before the drives start (:func:`wheel_directions`).
        Zeros when there is no motion left.
        """
        if not self.segments or t >= self.duration:
            return np.zeros(3)
        starts = [0.0, *self.corner_times]
        k = int(np.searchsorted(starts, t, side='right')) - 1
        return self._delta[max(k, 0)].copy()

    def sample(self, t):
        """Return (q_r(t), q_r_dot(t)) with the heading of q_r wrapped to (-pi, pi]."""
        scalar = np.ndim(t) == 0
        if scalar and self.segments:
            return self._sample_one(float(t))
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if not self.segments:
            q = np.tile(self.start, (len(t), 1))
            return (q[0], np.zeros(3)) if scalar else (q, np.zeros_like(q))
        clipped = np.clip(t, 0.0, self.duration)
        j = np.clip(np.searchsorted(self._t, clipped, side='right') - 1, 0, len(self._t) - 1)
        tau = clipped - self._t[j]
        s_dot = np.maximum(self._v[j] + self._a[j] * tau, 0.0)
        s = np.clip(self._s[j] + (self._v[j] + 0.5 * self._a[j] * tau) * tau, 0.0, 1.0)
        done = t >= self.duration
        s = np.where(done, 1.0, s)
        s_dot = np.where(done | (t <= 0.0), 0.0, s_dot)
        k = self._k[j]
        k = np.where(done, len(self.segments) - 1, k)
        q = self._origin[k] + s[:, None] * self._delta[k]
        q[:, 2] = wrap_angle(q[:, 2])
        q_dot = s_dot[:, None] * self._delta[k]
        return (q[0], q_dot[0]) if scalar else (q, q_dot)
