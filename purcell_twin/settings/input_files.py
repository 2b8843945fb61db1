"""Reading a user's input file as text or TOML, with one-line errors for a folder, a missing, unreadable or
oversized file, text that is not UTF-8, or TOML that does not parse."""

from __future__ import annotations

import tomllib
from pathlib import Path

from twin.errors import ConfigError

# far beyond any parameter, path or TARGETS file (a dense recorded path of 1e5 waypoints is a few MB); it bounds
# what a pipe or a device (--params /dev/zero) can make a command read
MAX_INPUT_BYTES = 16 * 2**20


def read_input(path: Path, label: str, expected: str) -> str:
    """The text of ``path`` (a file, or a pipe or device such as /dev/stdin, read up to
    :data:`MAX_INPUT_BYTES`); ``label`` (``--params x.toml``) starts every error, ``expected`` names the kinds
    of file wanted (``a .toml or .json file``)."""
    if path.is_dir():
        raise ConfigError(f"{label}: is a folder; give {expected}")
    try:
        with path.open("rb") as fh:
            data = fh.read(MAX_INPUT_BYTES + 1)
    except FileNotFoundError:
        raise ConfigError(f"{label}: no such file") from None
    except OSError as exc:
        raise ConfigError(f"{label}: cannot be read ({exc.strerror or exc})") from None
    if len(data) > MAX_INPUT_BYTES:
        raise ConfigError(f"{label}: larger than {MAX_INPUT_BYTES // 2**20} MiB; give {expected}")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{label}: not UTF-8 text (byte {exc.start} is {data[exc.start]:#04x}); give {expected}"
        ) from None
    return text.replace("\r\n", "\n").replace("\r", "\n")  # the newlines as a file read as text has them


def read_toml_input(path: Path, label: str) -> tuple[str, dict]:
    """The text and the table of a TOML file a command reads (a SWEEP or TARGETS file); ``label`` names its
    role in the errors, which start with the file's name."""
    text = read_input(path, f"{label} {path}", "a .toml file")
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
