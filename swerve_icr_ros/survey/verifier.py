"""
Check a recorded survey run: coverage at survey speed and wheels on unswept floor.

Independent of the planner (it shares no code with it): it takes any recording of
base_link poses with time stamps, from a simulation or a real robot.

The area (a rectangle or a convex polygon) is a raster of cells of about ``cell_size``
over its bounding box; the cells whose centres lie inside it count. A cell is *swept* at
the first time its centre lies inside the footprint rectangle while the sensor centre
moves at survey speed within +-``speed_tolerance``. Between two recorded poses the pose
is interpolated linearly (heading unwrapped) in steps that move no footprint or wheel
point more than half a cell, so a 2 in/s run recorded at 100 Hz (0.5 mm a step) is exact
to a cell. A wheel contact is the disc of diameter ``contact_width`` around its point
(and always the cell under the point); a *violation* is a contact cell of the area not
swept strictly earlier. The sensor speed is |C(t + w/2) - C(t - w/2)| / w of the
footprint centre C over ``speed_window`` w around each recorded interval (its caveat:
stops blur over w / 2).
"""

from dataclasses import asdict, dataclass, field
import math
from typing import Optional, Sequence

import numpy as np


@dataclass
class WheelViolation:
    """One stretch of time during which one wheel touched unswept area floor."""

    wheel: str
    t_start: float
    t_end: float
    x: float
    y: float
    cells: int


@dataclass
class SurveyReport:
    """What the run achieved; the rasters are kept for figures but left out of to_dict()."""

    area: tuple
    area_size: float
    cell_size: tuple
    coverage: float
    uncovered_area: float
    uncovered_box: Optional[tuple]
    violations: list
    violation_area: float
    total_time: float
    swept_time: float
    speed: dict
    survey_speed: float
    speed_tolerance: float
    first_swept: np.ndarray = field(repr=False)
    violated: np.ndarray = field(repr=False)
    inside: np.ndarray = field(repr=False)
    x_centres: np.ndarray = field(repr=False)
    y_centres: np.ndarray = field(repr=False)

    def to_dict(self) -> dict:
        """Return the report as plain JSON-ready values (no rasters)."""
        out = {k: v for k, v in asdict(self).items()
               if k not in ('first_swept', 'violated', 'inside', 'x_centres', 'y_centres')}
        out['violation_count'] = len(self.violations)
        return out


def area_vertices(area) -> np.ndarray:
    """
    Return the counter-clockwise vertices (k, 2) of an area given as a rectangle or polygon.

    Four numbers are [x_min, y_min, x_max, y_max]; otherwise flat or (k, 2) vertices.
    """
    values = np.asarray(area, float)
    if values.shape == (4,):
        x0, y0, x1, y1 = values
        values = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    points = values.reshape(-1, 2)
    twice_area = np.dot(points[:, 0], np.roll(points[:, 1], -1)) - np.dot(
        np.roll(points[:, 0], -1), points[:, 1])
    return points if twice_area > 0 else points[::-1].copy()


def _inside(vertices: np.ndarray, xc: np.ndarray, yc: np.ndarray) -> np.ndarray:
    """Return (ny, nx): cell centres left of or on every edge of the convex polygon."""
    gx, gy = np.meshgrid(xc, yc)
    inside = np.ones(gx.shape, bool)
    for (ax, ay), (bx, by) in zip(vertices, np.roll(vertices, -1, axis=0)):
        inside &= (bx - ax) * (gy - ay) - (by - ay) * (gx - ax) >= -1e-12
    return inside


def _grid(box, cell_size: float) -> tuple:
    x0, y0, x1, y1 = box
    nx, ny = (max(1, int(math.ceil((b - a) / cell_size - 1e-9))) for a, b in ((x0, x1), (y0, y1)))
    hx, hy = (x1 - x0) / nx, (y1 - y0) / ny
    return nx, ny, hx, hy, x0 + (np.arange(nx) + 0.5) * hx, y0 + (np.arange(ny) + 0.5) * hy


def _interval_speeds(t: np.ndarray, centre: np.ndarray, window: float) -> np.ndarray:
    mid = 0.5 * (t[:-1] + t[1:])
    lo = np.maximum(t[0], np.minimum(t[:-1], mid - 0.5 * window))
    hi = np.minimum(t[-1], np.maximum(t[1:], mid + 0.5 * window))
    at = [np.column_stack([np.interp(s, t, centre[:, 0]), np.interp(s, t, centre[:, 1])])
          for s in (lo, hi)]
    return np.hypot(*(at[1] - at[0]).T) / np.maximum(hi - lo, 1e-12)


def sensor_speeds(times, poses, footprint, window: float = 0.1) -> np.ndarray:
    """Return the footprint centre's speed over each recorded interval (N - 1,), m/s."""
    t, pose = np.asarray(times, float), np.asarray(poses, float)
    box = np.asarray(footprint, float)
    centre = 0.5 * (box[:2] + box[2:])
    cos, sin = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    centres = pose[:, :2] + np.column_stack([cos * centre[0] - sin * centre[1],
                                             sin * centre[0] + cos * centre[1]])
    return _interval_speeds(t, centres, window)


def _densify(t, pose, reach, step):
    """Return dense times, poses and the index of the recorded interval of each sample."""
    travel = np.hypot(*np.diff(pose[:, :2], axis=0).T) + np.abs(np.diff(pose[:, 2])) * reach
    steps = np.maximum(1, np.ceil(travel / step).astype(int))
    interval = np.repeat(np.arange(len(steps)), steps)
    start = np.repeat(np.cumsum(steps) - steps, steps)
    fraction = (np.arange(len(interval)) - start) / steps[interval]
    dense = pose[interval] + fraction[:, None] * (pose[interval + 1] - pose[interval])
    times = t[interval] + fraction * (t[interval + 1] - t[interval])
    return (np.append(times, t[-1]), np.vstack([dense, pose[-1]]),
            np.append(interval, len(steps) - 1))


def _thin(index: np.ndarray, pose: np.ndarray, reach: float, step: float) -> np.ndarray:
    """
    Return the samples of ``index`` to keep so that no point moves ``step`` between two.

    With moves of at most d a sample, a sample is kept when its travel bin of width
    step - d differs from the last one's, and at both ends of each unbroken run.
    """
    if len(index) < 3:
        return index
    p = pose[index]
    move = np.hypot(*np.diff(p[:, :2], axis=0).T) + np.abs(np.diff(p[:, 2])) * reach
    run_break = np.diff(index) > 1
    move[run_break] = 0.0
    width = step - move.max()
    if width <= 0.0:
        return index
    travel_bin = np.floor(np.concatenate([[0.0], np.cumsum(move)]) / width)
    keep = np.zeros(len(index), bool)
    keep[0] = keep[-1] = True
    keep[1:] |= np.diff(travel_bin) > 0
    keep[:-1] |= run_break
    keep[1:] |= run_break
    return index[keep]


def _sweep(first, xc, yc, times, poses, box, budget=600_000):
    """
    Set ``first`` (ny, nx) to the earliest time each cell centre is inside the box.

    Samples go in chunks whose cells x samples stay within ``budget`` (memory bound).
    """
    corners = np.array([[box[0], box[1]], [box[2], box[1]], [box[2], box[3]], [box[0], box[3]]])
    k, chunk = 0, 64
    while k < len(times):
        t, p = times[k:k + chunk], poses[k:k + chunk]
        c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
        ox = p[:, 0:1] + c[:, None] * corners[:, 0] - s[:, None] * corners[:, 1]
        oy = p[:, 1:2] + s[:, None] * corners[:, 0] + c[:, None] * corners[:, 1]
        i0, i1 = np.searchsorted(xc, ox.min()), np.searchsorted(xc, ox.max(), side='right')
        j0, j1 = np.searchsorted(yc, oy.min()), np.searchsorted(yc, oy.max(), side='right')
        if len(t) * max(0, i1 - i0) * max(0, j1 - j0) > budget and chunk > 1:
            chunk //= 2
            continue
        k, chunk = k + len(t), 64
        if i0 >= i1 or j0 >= j1:
            continue
        gx, gy = np.meshgrid(xc[i0:i1], yc[j0:j1])
        dx, dy = gx.ravel()[None, :] - p[:, 0:1], gy.ravel()[None, :] - p[:, 1:2]
        lx, ly = c[:, None] * dx + s[:, None] * dy, -s[:, None] * dx + c[:, None] * dy
        inside = (lx >= box[0]) & (lx <= box[2]) & (ly >= box[1]) & (ly <= box[3])
        hit = inside.any(axis=0)
        when = np.where(hit, t[inside.argmax(axis=0)], np.inf).reshape(gx.shape)
        np.minimum(first[j0:j1, i0:i1], when, out=first[j0:j1, i0:i1])


def _wheel_contacts(points, radius, x0, y0, hx, hy, nx, ny):
    """Return (sample, flat cell) pairs of every area cell under a wheel's contact disc."""
    reach_i, reach_j = int(math.ceil(radius / hx)) + 1, int(math.ceil(radius / hy)) + 1
    di, dj = np.meshgrid(np.arange(-reach_i, reach_i + 1), np.arange(-reach_j, reach_j + 1))
    di, dj = di.ravel(), dj.ravel()
    fi, fj = (points[:, 0] - x0) / hx, (points[:, 1] - y0) / hy
    ci, cj = np.floor(fi).astype(int), np.floor(fj).astype(int)
    i, j = ci[:, None] + di[None, :], cj[:, None] + dj[None, :]
    distance = np.hypot((i + 0.5 - fi[:, None]) * hx, (j + 0.5 - fj[:, None]) * hy)
    touch = (distance <= radius) | ((di == 0) & (dj == 0))[None, :]
    touch &= (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
    sample, column = np.nonzero(touch)
    return sample, j[sample, column] * nx + i[sample, column]


def _speed_stats(speeds, durations, survey_speed, tolerance) -> dict:
    moving = np.abs(speeds - survey_speed) <= 0.5 * survey_speed
    stats = {'max': float(speeds.max()) if len(speeds) else 0.0,
             'survey_motion_time': float(durations[moving].sum())}
    if np.any(moving):
        v, w = speeds[moving], durations[moving]
        mean = float(np.average(v, weights=w)) if w.sum() > 0 else float(v.mean())
        band = np.abs(v - survey_speed) <= tolerance * survey_speed
        stats.update(mean=mean, min=float(v.min()), max_in_survey=float(v.max()),
                     std=float(math.sqrt(np.average((v - mean) ** 2, weights=w)))
                     if w.sum() > 0 else 0.0,
                     within_tolerance=float(w[band].sum() / w.sum()) if w.sum() > 0 else 1.0)
    return stats


def verify_survey(times: Sequence[float], poses: np.ndarray, footprint: Sequence[float],
                  wheel_points: np.ndarray, contact_width: float, area: Sequence[float],
                  survey_speed: float, wheel_names: Sequence[str] = None,
                  cell_size: float = 0.005, speed_tolerance: float = 0.05,
                  speed_window: float = 0.1) -> SurveyReport:
    """
    Return the coverage, wheel violations, speed statistics and time of a recorded run.

    ``times`` (N,) s, increasing; ``poses`` (N, 3) base_link x, y, yaw in the area's frame;
    ``footprint`` [x_min, y_min, x_max, y_max] in base_link; ``area`` in the poses' frame,
    [x_min, y_min, x_max, y_max] or convex polygon vertices (flat or (k, 2));
    ``wheel_points`` (n, 2) contact points in base_link.
    """
    t, pose = np.asarray(times, float), np.array(poses, float)
    wheels = np.asarray(wheel_points, float).reshape(-1, 2)
    names = list(wheel_names) if wheel_names else [f'wheel {i}' for i in range(len(wheels))]
    if len(t) < 2 or pose.shape != (len(t), 3) or np.any(np.diff(t) <= 0):
        raise ValueError('need two or more poses (N, 3) with increasing times')
    pose[:, 2] = np.unwrap(pose[:, 2])
    vertices = area_vertices(area)
    (x0, y0), (x1, y1) = vertices.min(axis=0), vertices.max(axis=0)
    nx, ny, hx, hy, xc, yc = _grid((x0, y0, x1, y1), cell_size)
    inside = _inside(vertices, xc, yc)
    flat_inside = inside.ravel()
    radius = 0.5 * contact_width
    box = np.asarray(footprint, float)
    speeds = sensor_speeds(t, pose, box, speed_window)
    at_speed = np.abs(speeds - survey_speed) <= speed_tolerance * survey_speed
    corners = np.array([[box[0], box[1]], [box[2], box[3]], [box[0], box[3]], [box[2], box[1]]])
    reach = float(np.max(np.hypot(*np.vstack([corners, wheels]).T))) + radius
    dense_t, dense_pose, interval = _densify(t, pose, reach, 0.5 * min(hx, hy))
    first = np.full((ny, nx), np.inf)
    sweeping = _thin(np.nonzero(at_speed[interval])[0], dense_pose, reach, 0.5 * min(hx, hy))
    _sweep(first, xc, yc, dense_t[sweeping], dense_pose[sweeping], box)
    flat_first = first.ravel()
    violated = np.zeros(nx * ny, bool)
    violations = []
    c, s = np.cos(dense_pose[:, 2]), np.sin(dense_pose[:, 2])
    for w, (wx, wy) in enumerate(wheels):
        points = np.column_stack([dense_pose[:, 0] + c * wx - s * wy,
                                  dense_pose[:, 1] + s * wx + c * wy])
        sample, cell = _wheel_contacts(points, radius, x0, y0, hx, hy, nx, ny)
        bad = flat_inside[cell] & ~(flat_first[cell] < dense_t[sample])
        sample, cell = sample[bad], cell[bad]
        violated[cell] = True
        if len(sample) == 0:
            continue
        breaks = np.nonzero(np.diff(sample) > 1)[0] + 1
        for group in np.split(np.arange(len(sample)), breaks):
            k = group[0]
            violations.append(WheelViolation(
                names[w], float(dense_t[sample[k]]), float(dense_t[sample[group[-1]]]),
                float(xc[cell[k] % nx]), float(yc[cell[k] // nx]),
                int(len(np.unique(cell[group])))))
    violations.sort(key=lambda v: v.t_start)
    uncovered = ~np.isfinite(first) & inside
    box_out = None
    if np.any(uncovered):
        rows, cols = np.nonzero(uncovered)
        box_out = (float(xc[cols.min()] - 0.5 * hx), float(yc[rows.min()] - 0.5 * hy),
                   float(xc[cols.max()] + 0.5 * hx), float(yc[rows.max()] + 0.5 * hy))
    durations = np.diff(t)
    x, y = vertices.T
    return SurveyReport(
        tuple(float(v) for v in np.ravel(area)),
        0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))), (hx, hy),
        float(1.0 - uncovered.sum() / max(1, inside.sum())),
        float(uncovered.sum() * hx * hy), box_out, violations,
        float(violated.sum() * hx * hy), float(t[-1] - t[0]), float(durations[at_speed].sum()),
        _speed_stats(speeds, durations, survey_speed, speed_tolerance), float(survey_speed),
        float(speed_tolerance), first, violated.reshape(ny, nx), inside, xc, yc)
