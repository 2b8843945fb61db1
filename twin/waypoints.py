"""Waypoints as parameters: the built-in scenarios' names, what makes a path a waypoint file, and the checks every
waypoint list passes (at least two, finite, within range, no zero-length segment)."""

from __future__ import annotations

import numpy as np

from twin.errors import ConfigError

SCENARIOS = ("straight", "inclined", "combined")
FILE_SUFFIXES = (".csv", ".toml")
# |x| and |y| of every waypoint, m: far larger than any pool or lake course a 30 cm swimmer follows, and far
# below where the path geometry's squares and sums overflow
MAX_WAYPOINT_M = 1000.0


def is_waypoint_file(spec: str) -> bool:
    return spec.lower().endswith(FILE_SUFFIXES)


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
