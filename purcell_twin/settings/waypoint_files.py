"""Waypoint files (CSV with columns x, y in m, or TOML ``points = [[x, y], ...]``) read into parameters."""

from __future__ import annotations

import csv
import io
import tomllib
from pathlib import Path

import numpy as np

from purcell_twin.settings.input_files import read_input
from twin.errors import ConfigError
from twin.waypoints import check_points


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


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
