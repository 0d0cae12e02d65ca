"""
Figures and report files of a survey run, from a recording and the verifier's report.

``coverage.png``: the area, the floor swept at survey speed (coloured by when), unswept
cells, the wheel tracks and every violation; ``speed.png``: the sensor's speed against the
survey band; ``report.md`` and ``report.json``: coverage, violations, time and efficiency
= area / (sensor width x survey speed) / total time.
"""

import json
from pathlib import Path
from typing import Sequence

import matplotlib
matplotlib.use('Agg')  # files only; no display on a robot or in CI
from matplotlib.colors import ListedColormap  # noqa: E402
import matplotlib.patches as patches  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from swerve_icr_ros.survey.verifier import (  # noqa: E402
    area_vertices, sensor_speeds, SurveyReport)

WHEEL_COLOURS = ('tab:orange', 'tab:green', 'tab:purple', 'tab:brown', 'tab:pink',
                 'tab:olive', 'tab:cyan', 'tab:grey')

#: Swept floor: light to dark blue by time, clear of the gold unswept and red violated cells.
SWEPT_COLOURS = ListedColormap(matplotlib.colormaps['Blues'](np.linspace(0.2, 0.85, 256)))


def efficiency(report: SurveyReport, sensor_width: float) -> float:
    """Return area / (sensor width x survey speed) / total time of the run."""
    ideal = report.area_size / (sensor_width * report.survey_speed)
    return ideal / report.total_time if report.total_time > 0 else float('nan')


def _body_to_odom(poses: np.ndarray, point) -> np.ndarray:
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    return np.column_stack([poses[:, 0] + c * point[0] - s * point[1],
                            poses[:, 1] + s * point[0] + c * point[1]])


def _outline(pose, box) -> np.ndarray:
    x0, y0, x1, y1 = box
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]])
    return np.vstack([_body_to_odom(np.array([pose]), c) for c in corners])


def _fit(ax, point_sets, margin: float = 0.05) -> None:
    """Set the axes limits to hold every point, with ``margin`` of the span around."""
    points = np.vstack(point_sets)
    low, high = points.min(axis=0), points.max(axis=0)
    pad = margin * max(float(np.max(high - low)), 1e-3)
    ax.set_xlim(low[0] - pad, high[0] + pad)
    ax.set_ylim(low[1] - pad, high[1] + pad)


def coverage_figure(path: Path, poses: np.ndarray, report: SurveyReport, footprint,
                    wheel_points, wheel_names: Sequence[str]) -> None:
    """Write the map: swept floor by time, unswept cells, wheel tracks, violations."""
    vertices = area_vertices(report.area)
    hx, hy = report.cell_size
    fig, ax = plt.subplots(figsize=(10, 6))
    extent = (report.x_centres[0] - hx / 2, report.x_centres[-1] + hx / 2,
              report.y_centres[0] - hy / 2, report.y_centres[-1] + hy / 2)
    swept_inside = np.isfinite(report.first_swept) & report.inside
    swept = np.where(swept_inside, report.first_swept, np.nan)
    image = ax.imshow(swept, origin='lower', extent=extent, cmap=SWEPT_COLOURS, alpha=0.7,
                      interpolation='nearest')
    fig.colorbar(image, ax=ax, orientation='horizontal', shrink=0.6, pad=0.12,
                 label='swept at survey speed: time (s)')
    holes = np.where(report.inside & ~swept_inside, 1.0, np.nan)
    ax.imshow(holes, origin='lower', extent=extent, cmap=ListedColormap(['gold']),
              interpolation='nearest')
    bad = np.where(report.violated, 1.0, np.nan)
    ax.imshow(bad, origin='lower', extent=extent, cmap=ListedColormap(['red']),
              interpolation='nearest')
    ax.add_patch(patches.Polygon(vertices, closed=True, fill=False, lw=2, color='black',
                                 label='area'))
    ax.plot(poses[:, 0], poses[:, 1], color='grey', lw=0.8, ls='--', label='base_link')
    tracks = [_body_to_odom(poses, point) for point in wheel_points]
    for i, (track, name) in enumerate(zip(tracks, wheel_names)):
        ax.plot(track[:, 0], track[:, 1], lw=1.2, color=WHEEL_COLOURS[i % len(WHEEL_COLOURS)],
                label=f'wheel {name}')
    for k, pose in enumerate((poses[0], poses[-1])):
        outline = _outline(pose, footprint)
        ax.plot(outline[:, 0], outline[:, 1], color='black', lw=1.0,
                label='sensor at start and end' if k == 0 else None)
    if report.violations:
        ax.plot([v.x for v in report.violations], [v.y for v in report.violations], 'rx',
                ms=12, mew=2.5, label=f'violation ({len(report.violations)})')
    if report.uncovered_box:
        ax.plot([], [], 's', color='gold', label=f'unswept ({report.uncovered_area:.4f} m²)')
    ax.set_aspect('equal')
    _fit(ax, [vertices, poses[:, :2], *tracks, _outline(poses[0], footprint),
              _outline(poses[-1], footprint)])
    ax.set_xlabel('x (m, odom)')
    ax.set_ylabel('y (m, odom)')
    ax.set_title(f'coverage {100 * report.coverage:.2f} %, '
                 f'{len(report.violations)} wheel violations')
    ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def speed_figure(path: Path, times, poses, report: SurveyReport, footprint,
                 speed_window: float = 0.1) -> None:
    """Write the sensor's speed over time, the survey band shaded."""
    t = np.asarray(times, float)
    speed = sensor_speeds(t, poses, footprint, speed_window)
    v, tol = report.survey_speed, report.speed_tolerance
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for ax in (top, bottom):
        ax.plot(0.5 * (t[:-1] + t[1:]) - t[0], speed, lw=0.9, color='tab:blue',
                label='sensor centre speed')
        ax.axhspan(v * (1 - tol), v * (1 + tol), color='tab:green', alpha=0.25,
                   label=f'survey speed ±{100 * tol:.0f} %')
        ax.set_ylabel('speed (m/s)')
        ax.grid(alpha=0.3)
    bottom.set_ylim(v * (1 - 3 * tol), v * (1 + 3 * tol))
    bottom.set_title('survey band, zoomed', fontsize=9)
    top.set_title(f'sensor speed: {100 * report.speed.get("within_tolerance", 0):.1f} % of '
                  f'survey motion within ±{100 * tol:.0f} %')
    top.legend(fontsize=8, loc='upper right')
    bottom.set_xlabel('time (s)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _markdown(summary: dict, report: SurveyReport) -> str:
    speed = report.speed
    lines = ['# Survey report', '']
    if summary['notes']:
        lines += ['## Notes', ''] + [f'- {note}' for note in summary['notes']] + ['']
    lines += ['| quantity | value |', '|---|---|',
              f'| area | {summary["area_m2"]:.3f} m², {list(report.area)} |',
              f'| coverage at survey speed | {100 * report.coverage:.3f} % |',
              f'| unswept area | {report.uncovered_area:.5f} m² |',
              f'| wheel violations | {len(report.violations)} '
              f'({report.violation_area:.5f} m²) |',
              f'| total time | {report.total_time:.1f} s |',
              f'| time sweeping at survey speed | {report.swept_time:.1f} s |',
              f'| efficiency | {summary["efficiency"]:.3f} |',
              f'| survey speed mean / std | {speed.get("mean", float("nan")):.5f} / '
              f'{speed.get("std", float("nan")):.5f} m/s (target {report.survey_speed}) |',
              f'| survey motion within ±{100 * report.speed_tolerance:.0f} % | '
              f'{100 * speed.get("within_tolerance", float("nan")):.2f} % |',
              f'| top speed | {speed["max"]:.3f} m/s |']
    if 'estimated_time' in summary:
        lines.append(f'| planned time | {summary["estimated_time"]:.1f} s |')
    lines += ['', f'Efficiency = area / (sensor width {summary["sensor_width"]} m × survey '
              f'speed) / total time. Cells {report.cell_size[0] * 1000:.2f} mm.', '']
    if summary.get('segment_results'):
        lines += ['## Segments', '', '| segment | kind | outcome | start (s) | end (s) | '
                  'over the area: mean [min, max] (m/s) |', '|---|---|---|---|---|---|']
        lines += [_segment_row(r) for r in summary['segment_results']] + ['']
    if report.violations:
        lines += ['## Violations', '', '| wheel | from (s) | to (s) | x (m) | y (m) | cells |',
                  '|---|---|---|---|---|---|']
        lines += [f'| {v.wheel} | {v.t_start:.2f} | {v.t_end:.2f} | {v.x:.3f} | {v.y:.3f} | '
                  f'{v.cells} |' for v in report.violations[:50]]
        lines.append('')
    return '\n'.join(lines)


def _segment_row(result: dict) -> str:
    def at(t):
        return '' if t is None else f'{t:.2f}'
    cruise = result.get('cruise')
    speeds = (f'{cruise["mean"]:.5f} [{cruise["min"]:.5f}, {cruise["max"]:.5f}]'
              if cruise else '')
    outcome = result['outcome'] + (f': {result["reason"]}' if result.get('reason') else '')
    return (f'| {result["index"] + 1} {result["label"]} | {result["kind"]} | {outcome} | '
            f'{at(result.get("t_start"))} | {at(result.get("t_end"))} | {speeds} |')


def write_survey_report(output, times, poses, report: SurveyReport, footprint,
                        wheel_points, wheel_names: Sequence[str], sensor_width: float,
                        plan=None, speed_window: float = 0.1, notes: Sequence[str] = (),
                        segment_results: Sequence[dict] = ()) -> dict:
    """
    Write coverage.png, speed.png, report.md and report.json into ``output``.

    ``plan`` (a survey plan, optional) adds its estimated time and lane count; ``notes``
    (for example which segment failed, and when) head the report; ``segment_results``
    (dicts of :class:`~swerve_icr_ros.survey.execution.SegmentResult`) say how each
    segment ended and at what cruise speed. Return the summary written to report.json.
    """
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    poses = np.asarray(poses, float)
    summary = report.to_dict()
    summary.update(area_m2=report.area_size, sensor_width=float(sensor_width),
                   efficiency=efficiency(report, sensor_width), notes=list(notes))
    if plan is not None:
        summary.update(estimated_time=plan.estimated_time, lane_count=plan.lane_count,
                       planned_efficiency=plan.efficiency,
                       segments=[{'label': s.label, 'kind': s.kind, 'speed': s.speed,
                                  'poses': [[p.x, p.y, p.theta] for p in s.poses]}
                                 for s in plan.segments])
    if segment_results:
        summary['segment_results'] = [dict(r) for r in segment_results]
    coverage_figure(output / 'coverage.png', poses, report, footprint, wheel_points,
                    wheel_names)
    speed_figure(output / 'speed.png', times, poses, report, footprint, speed_window)
    (output / 'report.md').write_text(_markdown(summary, report))
    (output / 'report.json').write_text(json.dumps(summary, indent=2))
    return summary
