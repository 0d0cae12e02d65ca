"""
Driving a plan, without ROS: segment time limits, what each segment did, and the verdict.

The ``survey`` executable drives each :class:`~swerve_icr_ros.survey.planner.Segment` as
one path and waits for its end; the arithmetic of that lives here so that it is tested
without nodes. Times are seconds of the robot's clock (the odometry stamps; simulated time
with ``--sim``).
"""

from dataclasses import asdict, dataclass
from typing import Optional, Sequence

import numpy as np

from swerve_icr_ros.survey.verifier import sensor_speeds

#: Least coverage of a complete survey (issue 10's target).
MIN_COVERAGE = 0.995

#: Relative band of the survey speed the survey segments' cruise must stay in.
SPEED_BAND = 0.02


def segment_timeout(estimate: float, slack: float = 10.0) -> float:
    """Return how long a segment may take: twice its estimated duration plus ``slack`` s."""
    return 2.0 * estimate + slack


@dataclass
class SegmentResult:
    """How one segment ended: 'succeeded', 'aborted', 'canceled', 'timed out' or 'not run'."""

    index: int
    label: str
    kind: str
    speed: float
    outcome: str = 'not run'
    reason: str = ''
    t_start: Optional[float] = None
    t_end: Optional[float] = None
    cruise: Optional[dict] = None

    @property
    def succeeded(self) -> bool:
        """Return whether the controller reported the segment's path as SUCCEEDED."""
        return self.outcome == 'succeeded'

    def describe(self) -> str:
        """Return one sentence: which segment, how it ended and why, and when."""
        when = '' if self.t_start is None else f' (started at {self.t_start:.2f} s'
        if when and self.t_end is not None:
            when += f', ended at {self.t_end:.2f} s'
        when += ')' if when else ''
        why = f': {self.reason}' if self.reason else ''
        return f'segment {self.index + 1} ({self.label}, {self.kind}) {self.outcome}{why}{when}'

    def to_dict(self) -> dict:
        """Return the result as JSON-ready values."""
        return asdict(self)


def footprint_over_area(poses: np.ndarray, footprint, polygon: np.ndarray) -> np.ndarray:
    """
    Return, per pose, whether the footprint rectangle overlaps the convex area (N,) bool.

    Separating axes: two convex polygons are apart exactly when their projections onto the
    normal of some edge of either one do not overlap; touching counts as apart.
    """
    pose = np.asarray(poses, float)
    x0, y0, x1, y1 = footprint
    box = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
    corners = np.stack([pose[:, 0:1] + c * box[:, 0] - s * box[:, 1],
                        pose[:, 1:2] + s * box[:, 0] + c * box[:, 1]], axis=-1)   # (N, 4, 2)
    edges = np.roll(polygon, -1, axis=0) - polygon
    area_axes = np.broadcast_to(np.column_stack([-edges[:, 1], edges[:, 0]]),
                                (len(pose), len(polygon), 2))
    box_axes = np.stack([np.column_stack([c[:, 0], s[:, 0]]),
                         np.column_stack([-s[:, 0], c[:, 0]])], axis=1)           # (N, 2, 2)
    axes = np.concatenate([area_axes, box_axes], axis=1)                           # (N, m, 2)
    on_box = np.einsum('nmd,npd->nmp', axes, corners)
    on_area = np.einsum('nmd,pd->nmp', axes, polygon)
    apart = ((on_box.max(axis=2) <= on_area.min(axis=2))
             | (on_area.max(axis=2) <= on_box.min(axis=2)))
    return ~apart.any(axis=1)


def cruise_speeds(times: Sequence[float], poses: np.ndarray, footprint, polygon: np.ndarray,
                  t_start: float, t_end: float, window: float = 0.1) -> Optional[dict]:
    """
    Return the sensor speed statistics of a segment while it is over the area, or None.

    The recorded intervals in [t_start, t_end] with the footprint over the area (convex
    ``polygon``, (k, 2)) at both ends count. Speeds are the verifier's: the footprint
    centre over ``window`` s. Returns mean (time-weighted), min, max (m/s) and the time
    span used.
    """
    t = np.asarray(times, float)
    speeds = sensor_speeds(t, poses, footprint, window)
    over = footprint_over_area(poses, footprint, np.asarray(polygon, float))
    mask = over[:-1] & over[1:] & (t[:-1] >= t_start) & (t[1:] <= t_end)
    if not np.any(mask):
        return None
    weights = np.diff(t)[mask]
    return {'mean': float(np.average(speeds[mask], weights=weights)),
            'min': float(speeds[mask].min()), 'max': float(speeds[mask].max()),
            'from': float(t[:-1][mask].min()), 'to': float(t[1:][mask].max())}


def survey_problems(results: Sequence[SegmentResult], coverage: float, violations: int,
                    survey_speed: float, min_coverage: float = MIN_COVERAGE,
                    speed_band: float = SPEED_BAND) -> list:
    """
    Return why the survey is not complete and verified ([] when it is).

    Complete: every segment succeeded. Verified: coverage >= ``min_coverage``, no wheel
    violation, and every survey segment within +-``speed_band`` of the survey speed all
    the time its sensor is over the area.
    """
    problems = [result.describe() for result in results
                if not result.succeeded and result.outcome != 'not run']
    skipped = sum(result.outcome == 'not run' for result in results)
    if skipped:
        problems.append(f'{skipped} segment(s) not run')
    if coverage < min_coverage:
        problems.append(f'coverage {100 * coverage:.3f} % is below {100 * min_coverage:g} %')
    if violations:
        problems.append(f'{violations} wheel violation(s) on unswept floor')
    low, high = survey_speed * (1 - speed_band), survey_speed * (1 + speed_band)
    for result in results:
        if result.kind == 'survey' and result.succeeded and result.cruise:
            cruise = result.cruise
            if cruise['min'] < low or cruise['max'] > high:
                problems.append(
                    f'segment {result.index + 1} ({result.label}) swept the area at '
                    f'{cruise["min"]:.5f} to {cruise["max"]:.5f} m/s, outside '
                    f'{survey_speed:g} m/s +-{100 * speed_band:g} %')
    return problems
