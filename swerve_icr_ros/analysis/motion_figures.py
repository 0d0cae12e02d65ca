"""
The motion demo's numbers and figures: goals side by side and a path, from recorded runs.

A goal run is a :class:`~swerve_icr_ros.analysis.figures.Run`; :func:`goal_row` gives the
issue's table (2 % band, when the pose stays within 1 mm and 1 mrad and its ratio to the
time-optimal bound, overshoot, final error, peak |psi| and peak |d psi/dt|). A path run is
a :class:`PathRun`; :func:`path_row` measures its straight parts (cross-track error,
speed, heading) away from the corners. Everything is computed from the recorded ground
truth and commands by the definitions, not by the motion code (no ROS).
"""

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Sequence

import matplotlib
matplotlib.use('Agg')  # files only
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from swerve_icr_ros.analysis.figures import Run, settling_time  # noqa: E402
from swerve_icr_ros.core.se2 import wrap_angle  # noqa: E402

#: The arrival band of the issue: the pose within 1 mm and 1 mrad of the goal.
ARRIVAL_M, ARRIVAL_RAD = 1e-3, 1e-3


def drive_rates(t: np.ndarray, drive: np.ndarray) -> np.ndarray:
    """
    Return |d|psi_i|/dt| between consecutive commands, (N-1, n), in rad/s^2.

    Magnitudes: a steer flip that changes the sign of psi_i is no change of wheel speed.
    """
    return np.abs(np.diff(np.abs(drive), axis=0)) / np.diff(t)[:, None]


def arrival_time(run: Run) -> float:
    """Return the first time after which the pose stays within 1 mm and 1 mrad (NaN if not)."""
    e = np.asarray(run.goal.as_array()) - run.pose
    e[:, 2] = np.remainder(e[:, 2] + math.pi, 2.0 * math.pi) - math.pi
    outside = (np.hypot(e[:, 0], e[:, 1]) > ARRIVAL_M) | (np.abs(e[:, 2]) > ARRIVAL_RAD)
    if outside[-1]:
        return math.nan
    last = np.nonzero(outside)[0]
    return float(run.t[last[-1] + 1] if len(last) else run.t[0])


def overshoot(run: Run) -> tuple:
    """
    Return (position mm, heading mrad) the pose went past the goal, along its step.

    Position: the largest -e . d over the run, d the unit vector from the start to the goal
    in the plane; heading: the largest -e_theta sign(step). Zero if it never passed.
    """
    goal = np.asarray(run.goal.as_array())
    step = goal - run.pose[0]
    e = goal - run.pose
    d = step[:2] / max(np.linalg.norm(step[:2]), 1e-12)
    past_xy = float(np.max(-(e[:, :2] @ d)))
    past_yaw = float(np.max(-e[:, 2] * np.sign(step[2])))
    return 1e3 * max(0.0, past_xy), 1e3 * max(0.0, past_yaw)


def goal_row(run: Run, bound: float) -> dict:
    """Return the table's numbers for a goal run; ``bound`` is the time-optimal duration (s)."""
    arrival = arrival_time(run)
    past_xy, past_yaw = overshoot(run)
    final = np.asarray(run.goal.as_array()) - run.pose[-1]
    rates = drive_rates(run.t, run.drive_speeds)
    return {
        'run': run.label,
        't 2% band (s)': settling_time(run),
        't within 1 mm & 1 mrad (s)': arrival,
        'ratio to the bound': arrival / bound,
        'overshoot (mm)': past_xy,
        'overshoot (mrad)': past_yaw,
        'final error (mm)': 1e3 * math.hypot(final[0], final[1]),
        'final error (mrad)': 1e3 * abs(float(wrap_angle(final[2]))),
        'peak abs(psi) (rad/s)': float(np.max(np.abs(run.drive_speeds))),
        'peak abs(dpsi/dt) (rad/s^2)': float(np.max(rates)),
    }


@dataclass
class PathRun:
    """
    One recorded path: ``waypoints`` (m, 3) from the start, the ``path_speed`` (m/s).

    ``t``, ``pose``, ``drive_speeds`` as in :class:`Run`; ``corner_margin`` (m): how far
    from each waypoint a straight part begins (deceleration and the tracking's settling).
    """

    label: str
    t: np.ndarray
    pose: np.ndarray
    drive_speeds: np.ndarray
    waypoints: np.ndarray
    path_speed: float
    corner_margin: float


def cross_track(run: PathRun) -> tuple:
    """
    Return (segment index, along (m), across (m)) per sample: the nearest segment.

    Across is positive to the left of the segment's direction.
    """
    n = len(run.pose)
    best = np.full(n, np.inf)
    index, along, across = np.zeros(n, int), np.zeros(n), np.zeros(n)
    for k in range(len(run.waypoints) - 1):
        a, b = run.waypoints[k, :2], run.waypoints[k + 1, :2]
        length = np.linalg.norm(b - a)
        u = (b - a) / length
        d = run.pose[:, :2] - a
        s = d @ u
        c = u[0] * d[:, 1] - u[1] * d[:, 0]
        distance = np.hypot(np.clip(s, 0.0, length) - s, c)
        closer = distance < best
        best[closer], index[closer], along[closer], across[closer] = (
            distance[closer], k, s[closer], c[closer])
    return index, along, across


def straight_mask(run: PathRun) -> np.ndarray:
    """Return the samples on a straight part: ``corner_margin`` from both ends of a segment."""
    index, along, _ = cross_track(run)
    lengths = np.linalg.norm(np.diff(run.waypoints[:, :2], axis=0), axis=1)
    return (along >= run.corner_margin) & (along <= lengths[index] - run.corner_margin)


def ground_speed(run: PathRun) -> np.ndarray:
    """Return base_link's ground speed between consecutive samples (m/s), (N-1,)."""
    return np.hypot(*np.diff(run.pose[:, :2], axis=0).T) / np.diff(run.t)


def heading_error(run: PathRun) -> np.ndarray:
    """
    Return the heading error (rad) against the heading interpolated along each segment.

    The heading goes from one waypoint's to the next in proportion to the arc length.
    """
    index, along, _ = cross_track(run)
    w = run.waypoints
    lengths = np.linalg.norm(np.diff(w[:, :2], axis=0), axis=1)
    share = np.clip(along / lengths[index], 0.0, 1.0)
    wanted = w[index, 2] + share * (w[index + 1, 2] - w[index, 2])
    return np.remainder(run.pose[:, 2] - wanted + math.pi, 2.0 * math.pi) - math.pi


def path_row(run: PathRun) -> dict:
    """Return the path's numbers on its straight parts and at its end."""
    on = straight_mask(run)
    _, _, across = cross_track(run)
    speed = ground_speed(run)[on[1:] & on[:-1]]
    final = run.waypoints[-1] - run.pose[-1]
    return {
        'run': run.label,
        'cross-track RMS (mm)': 1e3 * float(np.sqrt(np.mean(across[on] ** 2))),
        'cross-track peak (mm)': 1e3 * float(np.max(np.abs(across[on]))),
        'speed min (% of path_speed)': 100.0 * float(speed.min()) / run.path_speed,
        'speed max (% of path_speed)': 100.0 * float(speed.max()) / run.path_speed,
        'heading error peak (mrad)': 1e3 * float(np.max(np.abs(heading_error(run)[on]))),
        'final error (mm)': 1e3 * math.hypot(final[0], final[1]),
        'peak abs(dpsi/dt) (rad/s^2)': float(np.max(drive_rates(run.t, run.drive_speeds))),
    }


def markdown_table(rows: Sequence[dict]) -> str:
    """Return rows of equal keys as a markdown table (4 significant digits; NaN: never)."""
    def cell(value) -> str:
        if isinstance(value, str):
            return value
        return 'never' if math.isnan(value) else f'{value:.4g}'
    keys = list(rows[0])
    lines = ['| ' + ' | '.join(keys) + ' |', '|' + '---|' * len(keys)]
    for row in rows:
        lines.append('| ' + ' | '.join(cell(v) for v in row.values()) + ' |')
    return '\n'.join(lines) + '\n'


def write_goal_comparison(runs: Sequence[Run], max_acceleration: float, bound: float,
                          path: Path) -> Path:
    """
    Draw the goal runs side by side: states, |psi_i| and |d psi_i/dt| against the limits.

    One column per run, rows shared in y; the time-optimal bound and the arrival are marked.
    """
    fig, axes = plt.subplots(3, len(runs), figsize=(6.0 * len(runs), 9.0), sharey='row',
                             sharex=True, squeeze=False)
    for column, run in zip(axes.T, runs):
        g = run.geometry
        for k, name in enumerate(('x (m)', 'y (m)', 'theta (rad)')):
            line, = column[0].plot(run.t, run.pose[:, k], label=name)
            column[0].axhline(run.goal.as_array()[k], color=line.get_color(), ls=':', lw=1)
        arrival = arrival_time(run)
        for ax in column:
            ax.axvline(bound, color='grey', ls='--', lw=1)
            if math.isfinite(arrival):
                ax.axvline(arrival, color='tab:green', ls='-.', lw=1)
            ax.grid(True, alpha=0.3)
        when = (f'within 1 mm & 1 mrad from {arrival:.2f} s (green)' if math.isfinite(arrival)
                else 'never within 1 mm & 1 mrad (it stops inside the goal tolerances)')
        column[0].set_title(f'{run.label}\n{when}\ngrey: the time-optimal bound {bound:.2f} s',
                            fontsize=9)
        for i, name in enumerate(g.names):
            column[1].plot(run.t, np.abs(run.drive_speeds[:, i]), lw=1, label=name)
            column[2].plot(run.t[1:], drive_rates(run.t, run.drive_speeds)[:, i], lw=1,
                           label=name)
        column[1].axhline(g.max_wheel_speed, color='red', ls='--', lw=1, label='Psi_max')
        column[2].axhline(max_acceleration, color='red', ls='--', lw=1,
                          label='max_wheel_acceleration')
        column[2].set_xlabel('t (s) from the goal')
    axes[0, 0].set_ylabel('state')
    axes[1, 0].set_ylabel('commanded |psi_i| (rad/s)')
    axes[2, 0].set_ylabel('|d psi_i/dt| between commands (rad/s^2)')
    for row in axes:
        row[-1].legend(fontsize=7, loc='center right')
    axes[2, 0].set_ylim(0.0, max(1.5 * max_acceleration, 1.0))
    return _save(fig, path)


def write_path_figure(run: PathRun, path: Path) -> Path:
    """Draw the path (planned and driven), the cross-track error and the speed over time."""
    index, along, across = cross_track(run)
    on = straight_mask(run)
    fig = plt.figure(figsize=(12.0, 8.0))
    ax = fig.add_subplot(1, 2, 1)
    ax.plot(run.waypoints[:, 0], run.waypoints[:, 1], 'o--', color='grey', label='path')
    ax.plot(run.pose[:, 0], run.pose[:, 1], color='tab:orange', lw=1.5, label='base_link')
    ax.set_aspect('equal')
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    ax.set_title(f'{run.label}: path in odom', fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    top = fig.add_subplot(3, 2, 2)
    top.plot(run.t, 1e3 * across, color='tab:blue', lw=1, label='cross-track error')
    top.plot(run.t[~on], 1e3 * across[~on], '.', color='lightgrey', ms=2,
             label=f'near a corner (< {1e3 * run.corner_margin:.0f} mm)')
    for limit in (-2.0, 2.0):
        top.axhline(limit, color='red', ls='--', lw=1)
    top.set_ylabel('cross-track (mm, left +)')
    top.set_title('cross-track error; red: the 2 mm peak target on the straights', fontsize=9)
    top.legend(fontsize=8)
    top.grid(True, alpha=0.3)
    corners = np.nonzero(np.diff(index))[0]
    if len(corners):
        zoom = fig.add_subplot(3, 2, 4)
        t_corner = run.t[corners[0]]
        near = np.abs(run.t - t_corner) <= 4.0
        zoom.plot(run.t[near], 1e3 * across[near], color='tab:blue', lw=1)
        zoom.plot(run.t[near & ~on], 1e3 * across[near & ~on], '.', color='lightgrey', ms=2)
        zoom.set_ylabel('cross-track (mm)')
        zoom.set_title(f'zoom: the first corner (t = {t_corner:.1f} s); grey: not a straight part',
                       fontsize=9)
        zoom.grid(True, alpha=0.3)
    bottom = fig.add_subplot(3, 2, 6, sharex=top)
    bottom.plot(run.t[1:], 1e3 * ground_speed(run), lw=1, label='ground speed')
    for share in (0.98, 1.02):
        bottom.axhline(1e3 * share * run.path_speed, color='red', ls='--', lw=1)
    bottom.set_ylim(0.0, 1.3e3 * run.path_speed)
    bottom.set_xlabel('t (s) from the path')
    bottom.set_ylabel('speed (mm/s)')
    bottom.set_title(f'speed; red: path_speed {1e3 * run.path_speed:.1f} mm/s +- 2 %',
                     fontsize=9)
    bottom.grid(True, alpha=0.3)
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    """Write ``fig`` as PNG to ``path`` and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ['arrival_time', 'cross_track', 'drive_rates', 'goal_row', 'ground_speed',
           'heading_error', 'markdown_table', 'overshoot', 'path_row',
           'PathRun', 'straight_mask', 'write_goal_comparison', 'write_path_figure']
