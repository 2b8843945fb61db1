"""Reading a user's input file as text, with one-line errors for a folder, a missing or unreadable file."""

from __future__ import annotations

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
