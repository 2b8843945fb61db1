"""Paths to follow: polylines from the built-in scenarios or waypoint files (CSV, TOML), and curves (arcs,
sampled curves) split into straight segments so that no point of the curve is farther than a tolerance."""

from __future__ import annotations

import csv
import io
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path as FilePath

import numpy as np

from twin.errors import ConfigError

SCENARIOS = ("straight", "inclined", "combined")


@dataclass(frozen=True)
class Path:
    """A polyline of waypoints (n, 2) in m; segment i runs from points[i] to points[i + 1]."""

    points: np.ndarray

    def __post_init__(self):
        pts = np.asarray(self.points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise ConfigError(f"path: expected at least two (x, y) waypoints, got an array of shape {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ConfigError("path: waypoints must be finite numbers (m)")
        lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        if np.any(lengths < 1e-9):
            raise ConfigError(f"path: waypoints {int(np.argmin(lengths))} and {int(np.argmin(lengths)) + 1} "
                              "coincide (zero-length segment)")
        object.__setattr__(self, "points", pts)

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


def simplify(samples, tolerance_m: float) -> np.ndarray:
    """Ramer-Douglas-Peucker: indices of the samples to keep (first and last always) such that every sample
    lies within ``tolerance_m`` of the segment between the kept samples around it."""
    pts = np.asarray(samples, dtype=float)
    keep = np.zeros(len(pts), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(pts) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        dist = point_segment_distance(pts[i + 1:j], pts[i], pts[j])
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
    raise ConfigError(f"path {name!r}: valid scenarios are {', '.join(SCENARIOS)}, or a .csv/.toml file")


def read_waypoints(file: str | FilePath) -> np.ndarray:
    """Waypoints from a CSV file (two columns x, y in m, optional header row) or a TOML file
    (``points = [[x, y], ...]``)."""
    path = FilePath(file)
    if not path.is_file():
        raise ConfigError(f"path file {path}: no such file")
    text = path.read_text()
    if path.suffix.lower() == ".toml":
        try:
            table = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"path file {path}: not valid TOML ({exc})") from None
        unknown = set(table) - {"points"}
        if unknown or "points" not in table:
            raise ConfigError(f"path file {path}: expected only 'points = [[x, y], ...]' (m), found keys "
                              f"{', '.join(sorted(table)) or 'none'}")
        rows = table["points"]
    elif path.suffix.lower() == ".csv":
        rows = [r for r in csv.reader(io.StringIO(text)) if r and any(c.strip() for c in r)]
        if rows and not _is_number(rows[0][0]):
            rows = rows[1:]  # header
    else:
        raise ConfigError(f"path file {path}: expected a .csv or .toml file")
    try:
        pts = np.array([[float(v) for v in row] for row in rows], dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"path file {path}: every waypoint needs two numbers x, y (m)") from None
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ConfigError(f"path file {path}: every waypoint needs exactly two numbers x, y (m)")
    return pts


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def load_path(spec: str, length_m: float, tolerance_m: float) -> Path:
    """A scenario by name, or a waypoint file simplified to the tolerance (collinear points merge)."""
    if spec in SCENARIOS:
        return scenario(spec, length_m)
    if not spec.lower().endswith((".csv", ".toml")):
        raise ConfigError(f"path {spec!r}: valid scenarios are {', '.join(SCENARIOS)}, or a .csv/.toml file")
    pts = read_waypoints(spec)
    try:
        Path(pts)  # rejects too few or coincident waypoints with the file's own numbering
    except ConfigError as exc:
        raise ConfigError(f"path file {spec}: {str(exc).removeprefix('path: ')}") from None
    return Path(pts[simplify(pts, tolerance_m)])
