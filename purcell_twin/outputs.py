"""Where a run writes: its folder, JSON and recording files, each checked before the run starts; a run
replaces only files of the kinds runs write, and writes each file whole (temporary name, then rename)."""

from __future__ import annotations

import json
import os
import tempfile
from fnmatch import fnmatch
from pathlib import Path

import numpy as np

from twin import config
from twin.errors import ConfigError
from twin.params import Params

# Every name a purcell-twin run writes into its --out folder (the union over the commands); --force
# replaces these and nothing else.
RUN_OUTPUTS = (
    "params.toml",
    "summary.json",
    "series.npz",
    "trajectory.png",
    "joints.png",
    "error.png",
    "comparison.png",
    "motor_step.png",
    "motor_ramp.png",
    "report.md",
    "sweep.toml",
    "sweep.parquet",
    "calibration.md",
    "calibration.json",
    "fitted.toml",
    "targets.toml",
    "series/*.csv",
    "table*.csv",
    "figures/*.png",
    "recordings/*.rrd",
    "recordings/*.rrd.partial",
)
RUN_SUBFOLDERS = ("figures", "recordings", "series")
RRD_MAGIC = b"RRF2"


def is_run_output(relative: str) -> bool:
    """Whether a path relative to a run folder (``figures/fig8.png``) is one a run writes."""
    return any(fnmatch(relative, pattern) for pattern in RUN_OUTPUTS)


def _foreign(folder: Path) -> list[str]:
    """The entries of ``folder`` that no run writes (a file of another name, a link, any other folder)."""
    found = []
    for entry in sorted(folder.iterdir()):
        if entry.name in RUN_SUBFOLDERS and entry.is_dir() and not entry.is_symlink():
            found += [
                f"{entry.name}/{e.name}"
                for e in sorted(entry.iterdir())
                if e.is_symlink() or not e.is_file() or not is_run_output(f"{entry.name}/{e.name}")
            ]
        elif entry.is_symlink() or not entry.is_file() or not is_run_output(entry.name):
            found.append(entry.name)
    return found


def _protected(path: Path) -> str | None:
    """Why ``path`` may never be replaced, or None: a filesystem root, the home folder, the current folder
    or one of its parents, a checkout."""
    real, cwd = path.resolve(), Path.cwd().resolve()
    if real == Path(real.anchor):
        return "is a filesystem root"
    if real == Path.home().resolve():
        return "is the home folder"
    if real == cwd or real in cwd.parents:
        return "is the current folder or one of its parents"
    if (real / ".git").exists():
        return "is a checkout (it holds .git)"
    return None


def _make_parents(path: Path, option: str) -> None:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{option} {path}: cannot create the folder ({exc.strerror or exc})") from None


def _probe_writable(folder: Path, option: str, shown: Path) -> None:
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".purcell-twin-probe-"):
            pass
    except OSError as exc:
        raise ConfigError(f"{option} {shown}: cannot write there ({exc.strerror or exc})") from None


def prepare(directory: str | Path, force: bool = False, option: str = "--out") -> Path:
    """Check and create a run folder before the run. An existing folder must be empty; with ``force`` it
    may also hold a previous run's outputs (only those), which are removed. A symbolic link, a filesystem
    root, the home or current folder and a checkout are refused with ``force``."""
    if str(directory).strip() == "":
        raise ConfigError(f"{option} '': give a folder name")
    path = Path(directory).expanduser()
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{option} {path}: exists and is not a folder")
    if path.is_dir() and any(path.iterdir()):
        if not force:
            raise ConfigError(
                f"{option} {path}: the folder exists and is not empty (use --force to replace a "
                "previous run's outputs in it)"
            )
        if path.is_symlink():
            raise ConfigError(
                f"{option} {path}: is a symbolic link; --force replaces files only in a real "
                f"folder (give {path.resolve()})"
            )
        reason = _protected(path)
        if reason:
            raise ConfigError(f"{option} {path}: {reason}; --force never replaces anything there")
        foreign = _foreign(path)
        if foreign:
            shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
            raise ConfigError(
                f"{option} {path}: holds files that are not a run's outputs ({shown}); --force "
                "replaces only a previous run's outputs: choose another folder"
            )
        for entry in path.iterdir():
            if entry.is_dir():
                for inner in entry.iterdir():
                    inner.unlink()
                entry.rmdir()
            else:
                entry.unlink()
    _make_parents(path, option)
    _probe_writable(path, option, path)
    return path


def prepare_resume(directory: str | Path, own: tuple[str, ...], option: str = "--out") -> Path:
    """An existing folder a run continues in: a real folder holding only the files named in ``own``, and
    writable; nothing in it is removed."""
    path = Path(directory).expanduser()
    if path.is_symlink():
        raise ConfigError(f"{option} {path}: is a symbolic link; give {path.resolve()}")
    others = sorted(entry.name for entry in path.iterdir() if entry.name not in own)
    if others:
        raise ConfigError(f"{option} {path}: holds files of its own ({', '.join(others[:3])}); give a new folder")
    _probe_writable(path, option, path)
    return path


def _ours(path: Path) -> bool:
    """Whether an existing file is a previous run's JSON summary or rerun recording."""
    try:
        if path.suffix.lower() == ".rrd":
            with open(path, "rb") as fh:
                return fh.read(len(RRD_MAGIC)) == RRD_MAGIC
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(data, dict) and "status" in data


def prepare_file(file: str, option: str) -> Path:
    """Check an output file path before the run and create its folder: not empty, not a folder, and, if it
    exists, one that a previous run wrote (a summary or a recording); anything else is refused."""
    if file.strip() == "":
        raise ConfigError(f"{option} '': give a file name")
    path = Path(file).expanduser()
    if path.is_dir():
        raise ConfigError(f"{option} {path}: is a folder; give a file name")
    if path.is_symlink() or (path.exists() and not path.is_file()):
        raise ConfigError(f"{option} {path}: is not a regular file")
    if path.exists() and not _ours(path):
        kind = "rerun recording" if option == "--rrd" else "purcell-twin summary"
        raise ConfigError(f"{option} {path}: exists and is not a {kind}; it is never replaced: choose another name")
    if path.parent.exists() and not path.parent.is_dir():
        raise ConfigError(f"{option} {path}: {path.parent} is not a folder")
    _make_parents(path.parent, option)
    _probe_writable(path.parent, option, path)
    return path


def write_whole(path: Path, write) -> Path:
    """Call ``write(file object)`` on a temporary file beside ``path``, then rename it into place."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".partial")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_text(path: Path, text: str) -> Path:
    """Write a text file whole."""
    return write_whole(Path(path), lambda fh: fh.write(text.encode()))


def write_json(path: str | Path, data: dict) -> Path:
    """Write ``data`` as indented JSON, whole."""
    return write_text(Path(path), json.dumps(data, indent=2) + "\n")


def write_run(directory: Path, params: Params, summary: dict, series: dict[str, np.ndarray]) -> list[Path]:
    """params.toml, summary.json and series.npz (flat arrays keyed by name) in ``directory``."""
    toml = write_text(directory / "params.toml", config.dumps(params, "toml"))
    npz = write_whole(directory / "series.npz", lambda fh: np.savez_compressed(fh, **series))
    return [toml, write_json(directory / "summary.json", summary), npz]
