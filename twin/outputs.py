"""A run's output folder: resolved parameters, the JSON summary, time series (NPZ) and figures."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from twin import config
from twin.errors import ConfigError
from twin.params import Params


def prepare(directory: str | Path, force: bool = False) -> Path:
    """Create the run folder; an existing non-empty folder is refused unless ``force`` (then emptied)."""
    path = Path(directory)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"--out {path}: exists and is not a folder")
    if path.is_dir() and any(path.iterdir()):
        if not force:
            raise ConfigError(f"--out {path}: the folder exists and is not empty (use --force to overwrite)")
        shutil.rmtree(path)
    path.mkdir(parents=True, exist_ok=True)
    return path


def write_json(path: str | Path, data: dict) -> Path:
    """Write ``data`` as indented JSON, creating parent folders."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path


def write_run(directory: Path, params: Params, summary: dict, series: dict[str, np.ndarray]) -> list[Path]:
    """params.toml, summary.json and series.npz (flat arrays keyed by name) in ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    toml = directory / "params.toml"
    toml.write_text(config.dumps(params, "toml"))
    npz = directory / "series.npz"
    np.savez_compressed(npz, **series)
    return [toml, write_json(directory / "summary.json", summary), npz]
