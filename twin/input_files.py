"""Reading a user's input file as text or TOML, with one-line errors for a folder, a missing or unreadable
file, or TOML that does not parse."""

from __future__ import annotations

import tomllib
from pathlib import Path

from twin.errors import ConfigError


def read_input(path: Path, label: str, expected: str) -> str:
    """The text of ``path``; ``label`` (``--params x.toml``) starts every error, ``expected`` names the kinds
    of file wanted (``a .toml or .json file``)."""
    if path.is_dir():
        raise ConfigError(f"{label}: is a folder; give {expected}")
    if not path.is_file():
        raise ConfigError(f"{label}: no such file")
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{label}: cannot be read ({exc})") from None


def read_toml_input(path: Path, label: str) -> tuple[str, dict]:
    """The text and the table of a TOML file a command reads (a SWEEP or TARGETS file); ``label`` names its
    role in the errors, which start with the file's name."""
    text = read_input(path, f"{label} {path}", "a .toml file")
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
