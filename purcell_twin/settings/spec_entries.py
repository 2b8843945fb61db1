"""What the input files of ``sweep``, ``calibrate`` and ``optimise`` check alike: one-line errors naming the
file and the entry, dotted parameter paths, unknown entries, tables, numbers and whole numbers in a range."""

from __future__ import annotations

import math

from purcell_twin.settings import config
from twin.errors import ConfigError


def entry_error(file: str, entry: str, why: str) -> ConfigError:
    return ConfigError(f"{file}: {entry}: {why}")


def parameter_meta(file: str, entry: str, path: str) -> dict:
    """The metadata of the parameter at a dotted path (unit, kind, range), or an error naming the entry."""
    try:
        return dict(config.field_meta(path))
    except ConfigError:
        raise entry_error(file, entry, f"unknown parameter {path!r}") from None


def refuse_unknown(file: str, prefix: str, table: dict, valid: set) -> None:
    """An error naming the first entry of ``table`` not in ``valid`` (``prefix`` + its key)."""
    extra = sorted(set(table) - valid)
    if extra:
        raise entry_error(file, f"{prefix}{extra[0]}", f"unknown entry (valid: {', '.join(sorted(valid))})")


def whole_number(file: str, entry: str, value, low: int, high: int | None = None) -> int:
    """``value`` if it is a whole number (not a flag) in [low, high]; else an error naming the entry."""
    if isinstance(value, int) and not isinstance(value, bool) and low <= value and (high is None or value <= high):
        return value
    wanted = f"from {low} to {high}" if high is not None else f">= {low}"
    raise entry_error(file, entry, f"{value!r}: a whole number {wanted}")


def one_of(file: str, entry: str, value, options) -> str:
    """``value`` if it is one of ``options``; else an error naming the entry and the options."""
    if value not in options:
        raise entry_error(file, entry, f"{value!r} is not one of {', '.join(options)}")
    return value


def number(file: str, entry: str, value, positive: bool = False) -> float:
    """``value`` as a float if it is a finite number (not a flag; > 0 with ``positive``); else an error."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise entry_error(file, entry, f"{value!r} is not a number")
    if positive and value <= 0:
        raise entry_error(file, entry, f"{value!r}: must be > 0")
    return float(value)


def table(file: str, entry: str, value) -> dict:
    """``value`` if it is a TOML table; else an error naming the entry."""
    if not isinstance(value, dict):
        raise entry_error(file, entry, "expected a table")
    return value
