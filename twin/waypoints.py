"""Waypoint files (CSV with columns x, y in m, or TOML ``points = [[x, y], ...]``) read into parameters."""

from __future__ import annotations

import csv
import io
import tomllib
from pathlib import Path

import numpy as np

from twin.errors import ConfigError
from twin.input_files import read_input

SCENARIOS = ("straight", "inclined", "combined")
FILE_SUFFIXES = (".csv", ".toml")
# |x| and |y| of every waypoint, m: far larger than any pool or lake course a 30 cm swimmer follows, and far
# below where the path geometry's squares and sums overflow
MAX_WAYPOINT_M = 1000.0


def is_waypoint_file(spec: str) -> bool:
    return spec.lower().endswith(FILE_SUFFIXES)


def read_waypoints(file: str | Path) -> np.ndarray:
    """Waypoints (n, 2) in m from a CSV file (two columns x, y, optional header row) or a TOML file."""
    path = Path(file)
    text = read_input(path, f"path file {path}", "a .csv or .toml file")
    if path.suffix.lower() == ".toml":
        try:
            table = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"path file {path}: not valid TOML ({exc})") from None
        unknown = set(table) - {"points"}
        if unknown or "points" not in table:
            raise ConfigError(
                f"path file {path}: expected only 'points = [[x, y], ...]' (m), found keys "
                f"{', '.join(sorted(table)) or 'none'}"
            )
        rows = table["points"]
    elif path.suffix.lower() == ".csv":
        rows = [r for r in csv.reader(io.StringIO(text)) if r and any(c.strip() for c in r)]
        if rows and not _is_number(rows[0][0]):
            rows = rows[1:]  # header
    else:
        raise ConfigError(f"path file {path}: expected a .csv or .toml file")
    if not rows:
        raise ConfigError(f"path file {path}: holds no waypoints (expected at least two rows x, y in m)")
    try:
        pts = np.array([[float(v) for v in row] for row in rows], dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"path file {path}: every waypoint needs two numbers x, y (m)") from None
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ConfigError(f"path file {path}: every waypoint needs exactly two numbers x, y (m)")
    return check_points(pts, f"path file {path}")


def check_points(points, origin: str = "path") -> np.ndarray:
    """Waypoints as an (n, 2) array in m, refused (naming ``origin``) unless there are at least two, all
    finite and within +-:data:`MAX_WAYPOINT_M` in x and y, and no two consecutive ones coincide."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
        raise ConfigError(f"{origin}: expected at least two (x, y) waypoints, got an array of shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ConfigError(f"{origin}: waypoints must be finite numbers (m)")
    far = np.flatnonzero(np.any(np.abs(pts) > MAX_WAYPOINT_M, axis=1))
    if far.size:
        x, y = pts[far[0]]
        raise ConfigError(
            f"{origin}: waypoint {far[0]} ({x:g}, {y:g}) m is out of range: valid |x|, |y| <= {MAX_WAYPOINT_M:g} m"
        )
    lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    if np.any(lengths < 1e-9):
        k = int(np.argmin(lengths))
        raise ConfigError(f"{origin}: waypoints {k} and {k + 1} coincide (zero-length segment)")
    return pts


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
