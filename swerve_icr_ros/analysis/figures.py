"""
Figures like the paper's 5-9 and the summary table, from a recorded run (no ROS).

The same code draws the library-only reproduction
(:mod:`swerve_icr_ros.analysis.paper_reproduction`)
and the demo recorded from the real topics (:mod:`swerve_icr_ros.analysis.demo`), so the two can be
compared figure for figure.
"""

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Sequence

import matplotlib
matplotlib.use('Agg')  # files only; no display on a robot or in CI
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from swerve_icr_ros.core.controller import exact_kp_bound, paper_kp_bound, pose_error  # noqa: E402
from swerve_icr_ros.core.kinematics import SwerveGeometry  # noqa: E402
from swerve_icr_ros.core.se2 import Pose2D, rotation  # noqa: E402

#: 1 - 1/e: the fraction of a first-order step reached after one time constant.
ONE_TAU_FRACTION = 1.0 - math.exp(-1.0)


@dataclass
class Run:
    """
    One recorded drive to a goal.

    ``t`` (N,) in s from the goal; ``pose`` (N, 3) the true x, y, theta; ``drive_speeds``
    and ``steer_angles`` (N, n) the commanded signed wheel rates (rad/s) and steer angles
    (rad); ``u`` (N, 3) the master input (m_dot_mx, m_dot_my, omega); ``kp`` the gain used.
    """

    label: str
    geometry: SwerveGeometry
    t: np.ndarray
    pose: np.ndarray
    drive_speeds: np.ndarray
    steer_angles: np.ndarray
    u: np.ndarray
    goal: Pose2D
    kp: float


def normalized_progress(run: Run) -> np.ndarray:
    """
    Return (x(t) - x0) / (x_d - x0) per state, (N, 3); NaN for a state with no step.

    The heading uses the wrapped error, so progress is measured along the short turn.
    """
    start = Pose2D(*run.pose[0])
    step = pose_error(run.goal, start)
    remaining = np.array([pose_error(run.goal, Pose2D(*p)) for p in run.pose])
    with np.errstate(invalid='ignore', divide='ignore'):
        progress = 1.0 - remaining / step
    progress[:, np.abs(step) < 1e-9] = np.nan
    return progress


def time_constant(run: Run) -> float:
    """
    Return tau: the mean over stepped states of the time progress first reaches 1 - 1/e.

    Linear interpolation between samples; NaN if the run never gets there.
    """
    progress = normalized_progress(run)
    times = []
    for k in range(3):
        p = progress[:, k]
        if np.all(np.isnan(p)):
            continue
        above = np.nonzero(p >= ONE_TAU_FRACTION)[0]
        if len(above) == 0:
            return math.nan
        j = above[0]
        if j == 0:
            times.append(run.t[0])
            continue
        frac = (ONE_TAU_FRACTION - p[j - 1]) / (p[j] - p[j - 1])
        times.append(run.t[j - 1] + frac * (run.t[j] - run.t[j - 1]))
    return float(np.mean(times)) if times else math.nan


def settling_time(run: Run, band: float = 0.02) -> float:
    """Return the first time after which every stepped state stays within ``band`` of its goal."""
    progress = normalized_progress(run)
    stepped = ~np.all(np.isnan(progress), axis=0)
    outside = np.any(np.abs(1.0 - progress[:, stepped]) > band, axis=1)
    if outside[-1]:
        return math.nan
    last_outside = np.nonzero(outside)[0]
    return float(run.t[last_outside[-1] + 1] if len(last_outside) else run.t[0])


def summary_row(run: Run) -> dict:
    """Return the table's numbers for one run (units in the keys)."""
    progress = normalized_progress(run)
    start = Pose2D(*run.pose[0])
    final_error = pose_error(run.goal, Pose2D(*run.pose[-1]))
    overshoot = np.nanmax(progress) - 1.0
    g = run.geometry
    return {
        'run': run.label,
        'k_p paper bound (1/s)': paper_kp_bound(pose_error(run.goal, start), g.wheel_radius,
                                                g.max_wheel_speed),
        'k_p exact bound (1/s)': exact_kp_bound(g, start, run.goal),
        'k_p used (1/s)': run.kp,
        'tau (s)': time_constant(run),
        't 2% (s)': settling_time(run),
        'overshoot (%)': 100.0 * max(0.0, float(overshoot)),
        'final position error (mm)': 1000.0 * math.hypot(final_error[0], final_error[1]),
        'final yaw error (mrad)': 1000.0 * abs(final_error[2]),
        'max drive speed (rad/s)': float(np.max(np.abs(run.drive_speeds))),
    }


def write_table(runs: Sequence[Run], path: Path) -> str:
    """Write the runs' summary as a markdown table to ``path`` and return it."""
    rows = [summary_row(r) for r in runs]
    keys = list(rows[0])
    lines = ['| ' + ' | '.join(keys) + ' |', '|' + '---|' * len(keys)]
    for row in rows:
        cells = [row[k] if isinstance(row[k], str) else f'{row[k]:.4g}' for k in keys]
        lines.append('| ' + ' | '.join(cells) + ' |')
    text = '\n'.join(lines) + '\n'
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(text)
    return text


def _module_labels(run: Run) -> list:
    g = run.geometry
    return [f'{name}{" (master)" if i == g.master else ""}' for i, name in enumerate(g.names)]


def _plot_motion(run: Run, ax) -> None:
    """Fig. 5: the footprint and wheel directions at intervals, start black, goal green."""
    g = run.geometry
    hull = np.vstack([g.positions, g.positions[:1]])
    arrow = 0.15 * max(np.ptp(g.positions[:, 0]), np.ptp(g.positions[:, 1]), 0.2)
    # Snapshots evenly spaced along the way (not in time, where they would bunch at the goal).
    travelled = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(run.pose, axis=0),
                                                                axis=1))])
    marks = np.linspace(0.0, travelled[-1], 6)
    indices = np.unique(np.minimum(np.searchsorted(travelled, marks), len(run.t) - 1))
    for n, k in enumerate(indices):
        x, y, theta = run.pose[k]
        corners = hull @ rotation(theta).T + (x, y)
        if n == 0:
            color = 'black'
        elif n == len(indices) - 1:
            color = 'green'
        else:  # intermediate footprints darken along the way, so they can be told apart
            color = str(0.75 - 0.4 * n / len(indices))
        ax.fill(corners[:, 0], corners[:, 1], color=color, alpha=0.06)
        ax.plot(corners[:, 0], corners[:, 1], color=color, lw=1.2)
        modules = g.positions @ rotation(theta).T + (x, y)
        heading = theta + run.steer_angles[k]
        sense = np.where(run.drive_speeds[k] < 0.0, -1.0, 1.0)
        ax.quiver(modules[:, 0], modules[:, 1], sense * np.cos(heading) * arrow,
                  sense * np.sin(heading) * arrow, angles='xy', scale_units='xy', scale=1,
                  color='tab:blue', width=0.004)
        ax.plot(modules[g.master, 0], modules[g.master, 1], 'o', color='tab:red', ms=4)
    ax.plot(run.pose[:, 0], run.pose[:, 1], color='tab:orange', lw=1.5, label='base_link path')
    ax.plot(run.goal.x, run.goal.y, 'x', color='green', ms=10, label='goal')
    ax.set_aspect('equal')
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    ax.set_title(f'Robot motion in odom ({run.label})\n'
                 'footprints along the way; arrows: wheel directions; red: master', fontsize=9)
    ax.legend(loc='lower right', fontsize=8)
    ax.grid(True, alpha=0.3)


def write_figures(run: Run, folder: Path) -> list:
    """Write figures like the paper's 5-9 as PNG into ``folder`` and return their paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    labels = _module_labels(run)
    paths = []

    def save(fig, name):
        path = folder / name
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)

    def time_plot(name, title, ylabel, curves, targets=None, limit=None):
        """Plot (label, values) curves over t; a target per label dotted, a limit dashed."""
        fig, ax = plt.subplots(figsize=(7, 4))
        for label, values in curves:
            line, = ax.plot(run.t, values, label=label)
            if targets is not None:
                ax.axhline(targets[label], color=line.get_color(), ls=':', lw=1)
        if limit is not None:
            ax.axhline(limit, color='red', ls='--', lw=1, label='Psi_max')
        ax.set_xlabel('t (s)')
        ax.set_ylabel(ylabel)
        ax.set_title(f'{title} ({run.label})')
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
        save(fig, name)

    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    _plot_motion(run, ax)
    save(fig, 'fig5_motion.png')

    time_plot('fig6_drive_speeds.png', 'Drive speeds', 'drive speed |psi| (rad/s)',
              [(label, np.abs(run.drive_speeds[:, i])) for i, label in enumerate(labels)],
              limit=run.geometry.max_wheel_speed)
    time_plot('fig7_steer_angles.png', 'Steer angles', 'steer angle phi (rad, base_link)',
              [(label, run.steer_angles[:, i]) for i, label in enumerate(labels)])
    states = ['x1 = x (m)', 'x2 = y (m)', 'x3 = theta (rad)']
    time_plot('fig8_states.png', f'State response, k_p = {run.kp:.4g} 1/s', 'state',
              [(name, run.pose[:, k]) for k, name in enumerate(states)],
              targets=dict(zip(states, (run.goal.x, run.goal.y, run.goal.theta))))
    inputs = ['u1 = m_dot_mx (m/s)', 'u2 = m_dot_my (m/s)', 'u3 = omega (rad/s)']
    time_plot('fig9_control_inputs.png', 'Control input from feedback linearization',
              'control input u = G^-1 u_tilde',
              [(name, run.u[:, k]) for k, name in enumerate(inputs)])
    return paths
