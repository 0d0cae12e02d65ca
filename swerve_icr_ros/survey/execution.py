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


def cruise_speeds(times: Sequence[float], poses: np.ndarray, footprint, t_start: float,
                  t_end: float, trim: float = 1.0, window: float = 0.1) -> Optional[dict]:
    """
    Return the sensor speed statistics of a segment's cruise, or None if it has none.

    The cruise is [t_start + trim, t_end - trim]: ``trim`` leaves out the start (steer
    alignment, acceleration) and the arrival. Speeds are the verifier's: the footprint
    centre over ``window`` s. Returns mean, min, max (m/s) and the time span used.
    """
    t = np.asarray(times, float)
    speeds = sensor_speeds(t, poses, footprint, window)
    middle = 0.5 * (t[:-1] + t[1:])
    mask = (middle >= t_start + trim) & (middle <= t_end - trim)
    if not np.any(mask):
        return None
    weights = np.diff(t)[mask]
    return {'mean': float(np.average(speeds[mask], weights=weights)),
            'min': float(speeds[mask].min()), 'max': float(speeds[mask].max()),
            'from': float(t_start + trim), 'to': float(t_end - trim)}


def survey_problems(results: Sequence[SegmentResult], coverage: float, violations: int,
                    survey_speed: float, min_coverage: float = MIN_COVERAGE,
                    speed_band: float = SPEED_BAND) -> list:
    """
    Return why the survey is not complete and verified ([] when it is).

    Complete: every segment succeeded. Verified: coverage >= ``min_coverage``, no wheel
    violation, and every survey segment's cruise within +-``speed_band`` of the survey
    speed.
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
                    f'segment {result.index + 1} ({result.label}) cruised at '
                    f'{cruise["min"]:.5f} to {cruise["max"]:.5f} m/s, outside '
                    f'{survey_speed:g} m/s +-{100 * speed_band:g} %')
    return problems
