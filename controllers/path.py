"""Paths to follow: polylines from the built-in scenarios or waypoint files (CSV, TOML), and curves (arcs,
sampled curves) split into straight segments so that no point of the curve is farther than a tolerance."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.params import Follow
from twin.errors import ConfigError
from twin.waypoints import SCENARIOS, check_points, is_waypoint_file


@dataclass(frozen=True)
class Path:
    """A polyline of waypoints (n, 2) in m; segment i runs from points[i] to points[i + 1]."""

    points: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "points", check_points(self.points))

    @property
    def n_segments(self) -> int:
        return len(self.points) - 1

    def length(self, i: int) -> float:
        return float(np.linalg.norm(self.points[i + 1] - self.points[i]))

    def heading(self, i: int) -> float:
        """Direction of segment i, rad from world x."""
        d = self.points[i + 1] - self.points[i]
        return math.atan2(d[1], d[0])

    def cross_track(self, i: int, xy) -> np.ndarray:
        """Signed distance (m) of points to segment i's line, positive to the left of its direction."""
        a, d = self.points[i], (self.points[i + 1] - self.points[i]) / self.length(i)
        rel = np.asarray(xy, dtype=float) - a
        return d[0] * rel[..., 1] - d[1] * rel[..., 0]

    def segment_error(self, i: int, xy) -> np.ndarray:
        """Signed distance (m) of points to segment i itself, its ends included (past an end it is the
        distance to that end), with the sign of :meth:`cross_track`."""
        pts = np.asarray(xy, dtype=float)
        sign = np.where(self.cross_track(i, pts) < 0, -1.0, 1.0)
        return sign * point_segment_distance(pts, self.points[i], self.points[i + 1])

    def distance_to_end(self, xy) -> float:
        """Distance (m) of a point to the path's last waypoint."""
        return float(np.linalg.norm(np.asarray(xy, dtype=float) - self.points[-1]))

    def along(self, i: int, xy) -> np.ndarray:
        """Distance (m) along segment i's direction from its start, of the points' projections."""
        a, d = self.points[i], (self.points[i + 1] - self.points[i]) / self.length(i)
        return (np.asarray(xy, dtype=float) - a) @ d

    def as_dict(self) -> dict:
        return {"points_m": self.points.tolist()}


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (m) from points p (..., 2) to the segment ab."""
    d = b - a
    dd = d @ d
    u = np.clip(((p - a) @ d) / dd, 0.0, 1.0) if dd > 0 else np.zeros(np.shape(p)[:-1])
    return np.linalg.norm(p - (a + u[..., None] * d), axis=-1)


def _departure(pts: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """How far each of the points between a and b strays from a straight run from a to b, m: its distance to
    the segment, or how far it falls back along the segment behind a point before it (a path that doubles
    back is no straight run, however close its points lie to the chord)."""
    d = b - a
    along = (pts - a) @ d / np.linalg.norm(d) if d @ d > 0 else np.zeros(len(pts))
    back = np.maximum.accumulate(along) - along
    return np.maximum(point_segment_distance(pts, a, b), back)


def simplify(samples, tolerance_m: float) -> np.ndarray:
    """Ramer-Douglas-Peucker: indices of the samples to keep (first and last always) such that every sample
    lies within ``tolerance_m`` of the segment between the kept samples around it, in order along it."""
    pts = np.asarray(samples, dtype=float)
    keep = np.zeros(len(pts), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(pts) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        dist = _departure(pts[i + 1 : j], pts[i], pts[j])
        k = int(np.argmax(dist))
        if dist[k] > tolerance_m:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return np.flatnonzero(keep)


def arc(center, radius_m: float, start_rad: float, end_rad: float, tolerance_m: float) -> np.ndarray:
    """Vertices on a circular arc such that each chord's sagitta r (1 - cos(dphi / 2)) is at most the
    tolerance, so every point of the arc is within it of its chord."""
    if radius_m <= 0 or tolerance_m <= 0:
        raise ConfigError(f"arc: radius ({radius_m:g} m) and tolerance ({tolerance_m:g} m) must be positive")
    sweep = end_rad - start_rad
    max_step = 2 * math.acos(max(-1.0, 1 - tolerance_m / radius_m))
    n = max(1, math.ceil(abs(sweep) / max_step - 1e-12))
    phi = start_rad + sweep * np.arange(n + 1) / n
    return np.asarray(center, dtype=float) + radius_m * np.c_[np.cos(phi), np.sin(phi)]


def scenario(name: str, length_m: float) -> Path:
    """The paper's paths from the origin: ``straight`` (0 deg), ``inclined`` (45 deg), ``combined`` (45 deg
    for the first half, then 0 deg)."""
    diagonal = np.array([math.cos(math.pi / 4), math.sin(math.pi / 4)])
    if name == "straight":
        return Path(np.array([[0.0, 0.0], [length_m, 0.0]]))
    if name == "inclined":
        return Path(np.array([[0.0, 0.0], length_m * diagonal]))
    if name == "combined":
        corner = 0.5 * length_m * diagonal
        return Path(np.array([[0.0, 0.0], corner, corner + [0.5 * length_m, 0.0]]))
    raise ConfigError(f"path {name!r}: valid scenarios are {', '.join(SCENARIOS)}")


def load_path(f: Follow) -> Path:
    """The path of ``follow``: a scenario by name, or its waypoints (given, or read from a file) simplified
    to ``follow.tolerance_m``."""
    if f.path in SCENARIOS:
        return scenario(f.path, f.path_length_m)
    if f.path == "waypoints":
        pts = check_points(np.asarray(f.waypoints, dtype=float).reshape(-1, 2), "follow.waypoints")
    elif is_waypoint_file(f.path):
        raise ConfigError(
            f"follow.path = {f.path!r}: a waypoint file is read into follow.waypoints when the parameters are "
            "resolved (purcell_twin.settings.config.load); give the resolved parameters"
        )
    else:
        raise ConfigError(
            f"follow.path = {f.path!r}: valid are {', '.join(SCENARIOS)}, waypoints, or a .csv/.toml file"
        )
    return Path(pts[simplify(pts, f.tolerance_m)])
