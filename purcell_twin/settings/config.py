"""Resolve a parameter set from presets, TOML files and dotted overrides; validate; print it back."""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from controllers.gaits import AnchoredLoop
from controllers.primitives import steering_anchor
from controllers.shape_space import check_fourier_rows, check_gait_shape, commandable_limit, fourier_peak
from purcell_twin.settings.input_files import read_input
from purcell_twin.settings.params import Params
from purcell_twin.settings.waypoint_files import read_waypoints
from twin.errors import ConfigError
from twin.params import steps_per_control, whole_periods
from twin.waypoints import SCENARIOS, check_points, is_waypoint_file

DEFAULT_PRESET = "prototype"


def preset_names() -> list[str]:
    """Names of the bundled presets."""
    return sorted(
        p.name.removesuffix(".toml") for p in resources.files("twin.presets").iterdir() if p.name.endswith(".toml")
    )


def _read_toml(text: str, origin: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{origin}: not valid TOML ({exc})") from None


def read_params_file(file: str | Path) -> dict:
    """The overrides in a parameter file: TOML, or JSON (``.json``, as ``purcell-twin params --format json``
    prints them); ``-`` reads TOML from standard input."""
    path = Path(file)
    text = read_input(Path("/dev/stdin") if str(file) == "-" else path, f"--params {path}", "a .toml or .json file")
    if path.suffix.lower() != ".json":
        return _read_toml(text, f"--params {path}")
    try:
        table = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"--params {path}: not valid JSON ({exc})") from None
    if not isinstance(table, dict):
        raise ConfigError(f"--params {path}: expected a JSON object of parameter sections")
    return table


def preset_table(name: str) -> dict:
    if name not in preset_names():
        raise ConfigError(f"unknown preset {name!r} (valid: {', '.join(preset_names())})")
    text = resources.files("twin.presets").joinpath(f"{name}.toml").read_text()
    return _read_toml(text, f"preset {name}")


def _is_number(value: Any) -> bool:
    """A number as a parameter file writes one: an int or a float, not a flag (nor a string of digits)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_value(path: str, meta: Mapping[str, Any], value: Any) -> Any:
    kind = meta["kind"]
    if kind in ("num", "optnum"):
        if not _is_number(value):
            raise ConfigError(
                f"{path} = {value!r}: expected a number" + ("" if meta["unit"] == "-" else f" in {meta['unit']}")
            )
        value = float(value)
        lo, hi = meta["lo"], meta["hi"]
        bad = (
            not math.isfinite(value)
            or (lo is not None and (value <= lo if meta["lo_open"] else value < lo))
            or (hi is not None and value > hi)
        )
        if bad:
            left = "(" if meta["lo_open"] else "["
            rng = f"{left}{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
            unit = "" if meta["unit"] == "-" else f" {meta['unit']}"
            raise ConfigError(f"{path} = {value!r} is out of range: valid {rng}{unit}")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path} = {value!r}: expected an integer")
        if (meta["lo"] is not None and value < meta["lo"]) or (meta["hi"] is not None and value > meta["hi"]):
            raise ConfigError(f"{path} = {value!r} is out of range: valid [{meta['lo']}, {meta['hi']}]")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{path} = {value!r}: expected true or false")
        return value
    if kind == "choice":
        if value not in meta["options"]:
            raise ConfigError(f"{path} = {value!r}: valid choices are {', '.join(meta['options'])}")
        return value
    if kind == "pairs":
        wrong = ConfigError(f"{path} = {value!r}: expected a list of [{meta['names']}] pairs in {meta['unit']}")
        try:
            pairs = tuple((a, b) for a, b in value)
        except (TypeError, ValueError):
            raise wrong from None
        if isinstance(value, str) or not all(_is_number(c) for pair in pairs for c in pair):
            raise wrong
        pairs = tuple((float(a), float(b)) for a, b in pairs)
        if not all(math.isfinite(c) for pair in pairs for c in pair):
            raise ConfigError(f"{path}: every value must be a finite number in {meta['unit']}")
        return pairs
    if kind == "pathspec":
        if isinstance(value, str) and Path(value).is_dir():
            raise ConfigError(f"{path} = {value!r}: is a folder; give a .csv/.toml file of waypoints, or a scenario")
        if not isinstance(value, str) or not (value in (*SCENARIOS, "waypoints") or is_waypoint_file(value)):
            raise ConfigError(
                f"{path} = {value!r}: valid are {', '.join(SCENARIOS)}, waypoints (follow.waypoints), "
                "or a .csv/.toml file"
            )
        return value
    raise AssertionError(kind)


def _merge(obj: Any, table: Mapping, prefix: str) -> Any:
    """Return a copy of the dataclass ``obj`` with ``table``'s entries applied (validated)."""
    by_name = {f.name: f for f in dataclasses.fields(obj)}
    changes = {}
    for key, value in table.items():
        path = f"{prefix}{key}"
        if key not in by_name:
            raise ConfigError(f"unknown key {path!r} (valid in this section: {', '.join(by_name)})")
        meta = by_name[key].metadata
        if meta["kind"] == "section":
            if not isinstance(value, Mapping):
                raise ConfigError(f"{path} must be a table of settings, got {value!r}")
            changes[key] = _merge(getattr(obj, key), value, f"{path}.")
        else:
            if isinstance(value, Mapping):
                raise ConfigError(f"{path} is a setting, not a table")
            changes[key] = _check_value(path, meta, value)
    return dataclasses.replace(obj, **changes)


def nest(dotted: Mapping[str, Any]) -> dict:
    """A nested table (as a TOML file holds it) of dotted-path values."""
    table: dict = {}
    for path, value in dotted.items():
        node = table
        *parents, leaf = path.split(".")
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{path!r}: {part} is a setting, not a section")
        node[leaf] = value
    return table


def flatten(table: Mapping[str, Any], prefix: str = "") -> dict:
    """Dotted-path values of a nested table: the inverse of :func:`nest`."""
    out: dict = {}
    for key, value in table.items():
        if isinstance(value, Mapping):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def apply(params: Params, table: Mapping | None = None, dotted: Mapping[str, Any] | None = None) -> Params:
    """Apply a nested table and/or dotted-path overrides (``{"hydro.C_D": 1.2}``), validated."""
    if table:
        params = _merge(params, table, "")
    if dotted:
        params = _merge(params, nest(dotted), "")
    validate(params)
    return params


def load(
    preset: str = DEFAULT_PRESET, files: Sequence[str | Path] = (), dotted: Mapping[str, Any] | None = None
) -> Params:
    """Resolve a parameter set: defaults, then the preset, then each TOML file, then dotted overrides."""
    params = _merge(Params(), preset_table(preset), "")
    for f in files:
        params = _merge(params, read_params_file(f), "")
    return resolve_waypoints(apply(params, dotted=dotted))


def resolve_waypoints(params: Params) -> Params:
    """A waypoint file named by ``follow.path`` read into ``follow.waypoints`` (``follow.path = "waypoints"``),
    so that the resolved parameters hold the path itself, not a file name."""
    if not is_waypoint_file(params.follow.path):
        return params
    points = tuple(map(tuple, read_waypoints(params.follow.path).tolist()))
    return apply(params, dotted={"follow.path": "waypoints", "follow.waypoints": points})


PEAK_SAMPLES = 3001  # instants of a steering rotation's period at which its |alpha| is checked


@functools.lru_cache(maxsize=16)
def _entered_peak_rad(rows: tuple, amplitude_rad: float, period_s: float) -> float:
    """The largest |alpha| (rad) of a steering rotation's Fourier ``rows`` and of that loop as entered at the
    steering anchor (an AnchoredLoop sampled at PEAK_SAMPLES instants); cached, since every load checks the same
    defaults."""
    entered = AnchoredLoop(np.array(rows), steering_anchor(amplitude_rad), period_s)
    samples = entered(np.linspace(0.0, period_s, PEAK_SAMPLES))[0]
    return max(fourier_peak(rows), float(np.max(np.abs(samples))))


def validate(params: Params) -> None:
    """Cross-field checks that no single range can express."""
    steps_per_control(params)
    for name in ("period_s", "steer_period_s"):  # the follower's primitives run whole control periods
        whole_periods(getattr(params.follow, name), params.pd.period_s, f"follow.{name}")
    if params.follow.path == "waypoints":
        check_points(np.asarray(params.follow.waypoints, dtype=float).reshape(-1, 2), "follow.waypoints")
    limit = commandable_limit(params)
    g = params.gait
    check_gait_shape(g.kind, g.amplitude_rad, g.corners, g.ellipse_ratio, limit, g.fourier)
    if params.follow.amplitude_rad > limit + 1e-12:
        raise ConfigError(
            f"follow.amplitude_rad = {params.follow.amplitude_rad:g} rad is beyond the joint range "
            f"+-{limit:.4f} rad (geometry.joint_limit_rad less the joint zero offsets)"
        )
    f = params.follow
    for name in ("turn_left_fourier", "turn_right_fourier"):  # steering's rotations on the spot, as entered
        rows = check_fourier_rows(getattr(f, name), f"follow.{name}")
        peak = _entered_peak_rad(tuple(map(tuple, rows.tolist())), f.amplitude_rad, f.steer_period_s)
        if peak > limit + 1e-12:
            raise ConfigError(
                f"follow.{name}: the loop, entered at the steering anchor (-follow.amplitude_rad, 0), reaches "
                f"|alpha| = {peak:.4g} rad, beyond the joint range +-{limit:.4f} rad (geometry.joint_limit_rad less "
                "the joint zero offsets)"
            )


def field_meta(path: str) -> Mapping[str, Any]:
    """The metadata (kind, unit, provenance, doc, range) of the parameter at a dotted path."""
    *sections, leaf = path.split(".")
    node: Any = get(Params(), ".".join(sections)) if sections else Params()
    by_name = {f.name: f for f in dataclasses.fields(node)}
    if leaf not in by_name:
        raise ConfigError(f"unknown parameter {path!r}")
    return by_name[leaf].metadata


def get(params: Params, path: str) -> Any:
    """The value at a dotted path, e.g. ``get(p, "hydro.C_D")``."""
    node: Any = params
    for part in path.split("."):
        if not dataclasses.is_dataclass(node) or part not in {f.name for f in dataclasses.fields(node)}:
            raise ConfigError(f"unknown parameter {path!r}")
        node = getattr(node, part)
    return node


def to_dict(obj: Any) -> dict:
    """Nested plain dict of a parameter set; unset optional values are left out."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out[f.name] = to_dict(value)
        elif value is None:
            continue
        elif isinstance(value, tuple):
            out[f.name] = [list(v) for v in value]
        else:
            out[f.name] = value
    return out


def dumps(params: Params, fmt: str = "toml") -> str:
    """The resolved parameter set as TOML or JSON text (loadable back with ``load(files=...)``)."""
    data = to_dict(params)
    if fmt == "json":
        return json.dumps(data, indent=2)
    return tomli_w.dumps(data)


def describe(params: Params) -> str:
    """A table of every parameter: dotted path, value, unit, provenance and meaning."""
    rows = []

    def walk(obj, prefix):
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if dataclasses.is_dataclass(value):
                walk(value, f"{prefix}{f.name}.")
            else:
                m = f.metadata
                shown = "(derived)" if value is None else f"{value:.6g}" if isinstance(value, float) else repr(value)
                rows.append((prefix + f.name, shown, m["unit"], m["prov"], m["doc"]))

    walk(params, "")
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r[:4], widths)) + "  " + r[4] for r in rows)
