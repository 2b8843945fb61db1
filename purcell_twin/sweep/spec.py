"""A sweep's definition (SWEEP.toml): the command, the base overrides, the axes over dotted parameter paths
(a grid, or random or Latin-hypercube samples, seeded) and the repetitions over mocap seeds; validated and
expanded into runs, each a pure function of its overrides (its id is a hash of them)."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from itertools import product
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import qmc

from purcell_twin.runs import commands
from purcell_twin.settings import config
from purcell_twin.settings.input_files import read_toml_input
from purcell_twin.settings.spec_entries import entry_error, one_of, parameter_meta, refuse_unknown, whole_number
from twin.errors import ConfigError

COMMANDS = ("gait", "follow", "compare")  # the commands a sweep runs: those with a table row of scalars
DESIGNS = ("grid", "random", "lhs")
TOP_LEVEL = {"command", "preset", "repetitions", "base", "design", "axes"}
MAX_RUNS = 100_000


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its overrides of the preset (dotted paths) and its id."""

    dotted: dict

    @property
    def run_id(self) -> str:
        return hashlib.sha1(json.dumps(self.dotted, sort_keys=True).encode()).hexdigest()[:12]


@dataclass(frozen=True)
class SweepSpec:
    command: str
    preset: str
    repetitions: int
    base: dict
    design: str
    samples: int
    seed: int
    axes: dict  # path -> list of values (grid) or (low, high, integer) (random, lhs)
    source: str  # the file's text, kept beside the table so that a resumed sweep is the same sweep

    def runs(self) -> list[Run]:
        """Every run: the axes' points times the repetitions (mocap.seed 0 .. repetitions - 1)."""
        paths = list(self.axes)
        if self.design == "grid":
            points = [dict(zip(paths, values)) for values in product(*(self.axes[p] for p in paths))]
        else:
            unit = (
                qmc.LatinHypercube(d=len(paths), seed=self.seed).random(self.samples)
                if self.design == "lhs"
                else np.random.default_rng(self.seed).random((self.samples, len(paths)))
            )
            low = np.array([self.axes[p][0] for p in paths])
            high = np.array([self.axes[p][1] for p in paths])
            integer = [self.axes[p][2] for p in paths]
            points = [
                {p: (round(v) if i else float(v)) for p, v, i in zip(paths, low + u * (high - low), integer)}
                for u in unit
            ]
        seeds = [{"mocap.seed": k} for k in range(self.repetitions)] if self.repetitions > 1 else [{}]
        return [Run({**self.base, **point, **seed}) for point in points for seed in seeds]


def _refuse_unread(file: str, entry: str, command: str, path: str) -> None:
    """Refuse a parameter the sweep's command does not read."""
    section = path.split(".")[0]
    if section in commands.command(command).unread:
        raise entry_error(
            file, entry, f"{command} does not read the {section}.* parameters, so every run would be the same run"
        )


def load_sweep(file: str | Path) -> SweepSpec:
    """Read and check a SWEEP.toml; every run's parameters are resolved here, so that a bad value fails
    before any run starts, with the entry named."""
    name = str(file)
    text, table = read_toml_input(Path(file), "SWEEP")
    refuse_unknown(name, "", table, TOP_LEVEL)
    command = one_of(name, "command", table.get("command"), COMMANDS)
    preset = one_of(name, "preset", table.get("preset", config.DEFAULT_PRESET), config.preset_names())
    repetitions = whole_number(name, "repetitions", table.get("repetitions", 1), 1, 10_000)
    if repetitions > 1 and command != "follow":
        raise entry_error(name, "repetitions", f"repeats over mocap seeds, which only follow uses, not {command}")
    base = table.get("base", {})
    if not isinstance(base, dict):
        raise entry_error(name, "base", "a table of dotted parameter paths")
    for path in base:
        parameter_meta(name, f"base.{path}", path)
        _refuse_unread(name, f"base.{path}", command, path)
    design_table = table.get("design", {})
    if not isinstance(design_table, dict):
        raise entry_error(name, "design", "a table (kind, samples, seed)")
    design = one_of(name, "design.kind", design_table.get("kind", "grid"), DESIGNS)
    extra = sorted(set(design_table) - ({"kind"} if design == "grid" else {"kind", "samples", "seed"}))
    if extra:
        raise entry_error(name, f"design.{extra[0]}", f"does not apply to a {design} design")
    samples = whole_number(name, "design.samples", design_table.get("samples"), 1, 100_000) if design != "grid" else 0
    seed = whole_number(name, "design.seed", design_table.get("seed", 0), 0)
    axes_table = table.get("axes", {})
    if not isinstance(axes_table, dict) or not axes_table:
        raise entry_error(name, "axes", "a table of at least one dotted parameter path")
    axes: dict[str, Any] = {}  # a grid's list of values, or a sampled axis' (low, high, integer)
    for path, values in axes_table.items():
        meta = parameter_meta(name, f"axes.{path}", path)
        _refuse_unread(name, f"axes.{path}", command, path)
        if path in base:
            raise entry_error(name, f"axes.{path}", "is also in base")
        if design == "grid":
            if not isinstance(values, list) or not values:
                raise entry_error(name, f"axes.{path}", "a grid axis is a non-empty list of values")
            axes[path] = values
        else:
            if not isinstance(values, dict) or set(values) != {"low", "high"}:
                raise entry_error(name, f"axes.{path}", f"a {design} axis is {{low = ..., high = ...}}")
            if meta.get("kind") not in ("num", "int"):
                raise entry_error(name, f"axes.{path}", f"a {design} axis needs a number, not a {meta.get('kind')}")
            low, high = values["low"], values["high"]
            lo, hi = meta.get("lo"), meta.get("hi")
            if not low < high or (lo is not None and low < lo) or (hi is not None and high > hi):
                raise entry_error(name, f"axes.{path}", f"[{low}, {high}] must be a range within [{lo}, {hi}]")
            axes[path] = (low, high, meta.get("kind") == "int")
    points = math.prod(len(v) for v in axes.values()) if design == "grid" else samples
    if points * repetitions > MAX_RUNS:
        raise entry_error(name, "axes", f"{points * repetitions} runs; a sweep holds at most {MAX_RUNS}")
    spec = SweepSpec(command, preset, repetitions, base, design, samples, seed, axes, text)
    for run in spec.runs():
        try:
            config.load(preset, dotted=run.dotted)
        except ConfigError as exc:
            raise ConfigError(f"{name}: run {json.dumps(run.dotted, sort_keys=True)}: {exc}") from None
    return spec
