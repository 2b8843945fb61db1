"""A calibration's definition (TARGETS.toml): the experiments (a gait or a follow run, its measured metrics
with their uncertainties, or a measured pose series), the free parameters by dotted path with bounds and
a start, the named hypotheses (sets of further free parameters, each fitted over the same experiments and
compared), the held-out experiments and the fit's settings; validated before anything runs."""

from __future__ import annotations

import csv
import io
import json
import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from controllers.follower import EVENT_KINDS
from purcell_twin.runs.commands import command
from purcell_twin.runs.follow_score import SCORE_KEYS
from purcell_twin.runs.plants import PLANTS, plant_kind
from purcell_twin.settings import config
from purcell_twin.settings.input_files import read_input, read_toml_input
from purcell_twin.settings.spec_entries import (
    entry_error,
    number,
    one_of,
    parameter_meta,
    refuse_unknown,
    whole_number,
)
from purcell_twin.settings.spec_entries import table as _table
from twin.errors import ConfigError
from twin.trajectory import STEADY_CYCLES

COMMANDS = ("gait", "follow")
LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")  # scipy.optimize.least_squares's
TOP_LEVEL = {
    "preset",
    "plant",
    "loss",
    "f_scale",
    "max_evaluations",
    "diff_step",
    "starts",
    "seed",
    "base",
    "free",
    "hypotheses",
    "experiments",
}
HYPOTHESIS_KEYS = {"free"}
NAME = re.compile(r"[A-Za-z0-9_.-]+")  # an experiment's or a hypothesis's name: it names files
EXPERIMENT_KEYS = {"command", "held_out", "set", "metrics", "series"}
METRIC_KEYS = {"value", "sigma", "abs"}
SERIES_KEYS = {"file", "sigma_m", "sigma_rad"}
PLANT_PATHS = {name: str(command(name).plant_path) for name in ("gait", "follow")}  # the commands it fits

# the numeric metrics each command's JSON summary produces, as dotted names (checked against real runs)
_PRIMITIVE_METRICS = tuple(
    f"primitives.{name}.{m}"
    for name in ("translate", "rotate_left", "rotate_right")
    for m in ("dx_m", "dy_m", "dtheta_rad")
)
METRICS = {
    "gait": (
        "steady.dx_per_cycle_m",
        "steady.dy_per_cycle_m",
        "steady.dtheta_per_cycle_rad",
        "steady.y_peak_to_peak_m",
        "total.dx_m",
        "total.dy_m",
        "total.dtheta_rad",
    ),
    "follow": (
        *(key for key in SCORE_KEYS if key not in ("events_by_kind", "trigger_audit")),
        *(f"events_by_kind.{kind}" for kind in EVENT_KINDS),
        "n_translation_primitives",
        "n_rotation_primitives",
        "n_correction_episodes",
        "distance_to_end_m",
        *_PRIMITIVE_METRICS,
    ),
}


@dataclass(frozen=True)
class Free:
    """A fitted parameter: its dotted path, bounds and start (in its unit)."""

    path: str
    low: float
    high: float
    start: float
    unit: str


@dataclass(frozen=True)
class Target:
    """One measured metric of an experiment: value and uncertainty (one standard deviation); with ``magnitude``
    the model's absolute value is compared (a sense the measurement does not give)."""

    metric: str
    value: float
    sigma: float
    magnitude: bool = False

    def residual(self, model_value: float) -> float:
        """(model - measured) / sigma."""
        return (model_value - self.value) / self.sigma


@dataclass(frozen=True)
class Series:
    """A measured pose series (t s, x m, y m, theta rad), each sample a residual per coordinate. Its first
    sample is the gait's start; its frame is free (the model is placed by the best-fitting rigid motion).
    With the encoders' joint angles (alpha1 rear, alpha2 front, rad, as the encoders read them) the
    analytic model's joints follow them over the whole series instead of the gait."""

    file: str
    t: np.ndarray
    pose: np.ndarray
    sigma_m: float
    sigma_rad: float
    encoders: np.ndarray | None = None


@dataclass(frozen=True)
class Experiment:
    name: str
    command: str
    held_out: bool
    dotted: dict  # the experiment's conditions: its overrides of the parameters (dotted paths)
    targets: tuple[Target, ...]
    series: Series | None

    @property
    def steady(self) -> bool:
        """Whether a target is measured on the steady cycles (the run must become steady)."""
        return any(t.metric.startswith("steady.") for t in self.targets)

    @property
    def residual_count(self) -> int:
        """One residual per measured metric, and three (x, y, theta) per sample of the series."""
        return len(self.targets) + (0 if self.series is None else 3 * len(self.series.t))


@dataclass(frozen=True)
class Hypothesis:
    """A named explanation of the measurements: the free parameters it adds to the common ones."""

    name: str
    free: tuple[Free, ...]


@dataclass(frozen=True)
class TargetsSpec:
    file: str
    preset: str
    plant: str | None
    loss: str
    f_scale: float
    max_evaluations: int
    diff_step: float
    starts: int  # fits from the given start and starts - 1 Latin-hypercube points; the best is kept
    seed: int
    base: dict  # model overrides common to every experiment; they go into the fitted parameter file
    free: tuple[Free, ...]
    experiments: tuple[Experiment, ...]
    source: str
    hypotheses: tuple[Hypothesis, ...] = ()  # none: one fit of ``free``; else one fit per hypothesis, compared

    def under(self, hypothesis: Hypothesis) -> TargetsSpec:
        """The fit of one hypothesis: the common free parameters and the hypothesis's, no hypotheses."""
        return replace(self, free=self.free + hypothesis.free, hypotheses=())

    @property
    def fitted_on(self) -> tuple[Experiment, ...]:
        return tuple(e for e in self.experiments if not e.held_out)

    @property
    def held_out(self) -> tuple[Experiment, ...]:
        return tuple(e for e in self.experiments if e.held_out)

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The free parameters' lower and upper bounds (their units)."""
        return np.array([f.low for f in self.free]), np.array([f.high for f in self.free])

    def dotted(self, experiment: Experiment, values) -> dict:
        """The overrides of one model evaluation: base, the experiment's conditions, the plant, the free values."""
        dotted = {**self.base, **experiment.dotted}
        if self.plant is not None:
            dotted[PLANT_PATHS[experiment.command]] = self.plant
        dotted.update({f.path: float(v) for f, v in zip(self.free, values)})
        return dotted


def _overrides(file: str, entry: str, table: dict) -> dict:
    for path in table:
        parameter_meta(file, f"{entry}.{path}", path)
        if path in PLANT_PATHS.values():
            raise entry_error(file, f"{entry}.{path}", "the plant is the top-level `plant` (or --plant)")
    return dict(table)


def _free(file: str, path: str, table, entry: str | None = None) -> Free:
    entry = entry or f"free.{path}"
    meta = parameter_meta(file, entry, path)
    table = _table(file, entry, table)
    refuse_unknown(file, f"{entry}.", table, {"low", "high", "start"})
    if meta["kind"] not in ("num", "optnum"):  # optnum: a coefficient derived unless given, e.g. hydro.rear.c_n
        raise entry_error(file, entry, f"only a real-valued parameter can be fitted, not a {meta['kind']}")
    missing = sorted({"low", "high", "start"} - set(table))
    if missing:
        raise entry_error(file, f"{entry}.{missing[0]}", "missing (a free parameter has low, high and start)")
    low, high, start = (number(file, f"{entry}.{k}", table[k]) for k in ("low", "high", "start"))
    lo, hi = meta.get("lo"), meta.get("hi")
    lo_open = meta.get("lo_open")
    valid = (
        f"the parameter's range {'(' if lo_open or lo is None else '['}{'-inf' if lo is None else f'{lo:g}'}, "
        f"{'inf)' if hi is None else f'{hi:g}]'} {meta['unit']}"
    )
    if lo is not None and (low < lo or (lo_open and low == lo)):
        raise entry_error(file, f"{entry}.low", f"{low:g} is outside {valid}")
    if hi is not None and high > hi:
        raise entry_error(file, f"{entry}.high", f"{high:g} is outside {valid}")
    if not low < high:
        raise entry_error(file, entry, f"low {low:g} must be below high {high:g}")
    if not low <= start <= high:
        raise entry_error(file, f"{entry}.start", f"{start:g} is outside [low, high] = [{low:g}, {high:g}]")
    return Free(path, low, high, start, meta["unit"])


def _target(file: str, entry: str, command: str, metric: str, table) -> Target:
    if metric not in METRICS[command]:
        raise entry_error(
            file, entry, f"a {command} run does not produce this metric (it gives: {', '.join(METRICS[command])})"
        )
    table = _table(file, entry, table)
    refuse_unknown(file, f"{entry}.", table, METRIC_KEYS)
    for key in ("value", "sigma"):
        if key not in table:
            raise entry_error(
                file, f"{entry}.{key}", "missing (a measured metric has a value and its uncertainty sigma)"
            )
    magnitude = table.get("abs", False)
    if not isinstance(magnitude, bool):
        raise entry_error(file, f"{entry}.abs", f"{magnitude!r}: true or false")
    return Target(
        metric,
        number(file, f"{entry}.value", table["value"]),
        number(file, f"{entry}.sigma", table["sigma"], positive=True),
        magnitude,
    )


def read_series(file: Path, shown: str) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """A motion-capture CSV with the header t, x, y, theta (s, m, m, rad), optionally alpha1, alpha2 (rad,
    the encoders), and increasing times; (t, pose, encoder angles or None)."""
    text = read_input(file, shown, "a .csv file")
    rows = list(csv.reader(io.StringIO(text)))
    header = [c.strip() for c in rows[0]] if rows else []
    if header not in (["t", "x", "y", "theta"], ["t", "x", "y", "theta", "alpha1", "alpha2"]):
        raise ConfigError(
            f"{shown}: the first line must be the header t,x,y,theta (s, m, m, rad), optionally with "
            f"alpha1,alpha2 (rad), not {header}"
        )
    width = len(header)
    data = []
    for k, row in enumerate(rows[1:], start=2):
        if not any(c.strip() for c in row):
            continue
        try:
            values = [float(c) for c in row]
        except ValueError:
            raise ConfigError(f"{shown}: line {k}: {row!r} is not {width} numbers") from None
        if len(values) != width or not all(math.isfinite(v) for v in values):
            raise ConfigError(f"{shown}: line {k}: {row!r} is not {width} finite numbers")
        data.append(values)
    if len(data) < 2:
        raise ConfigError(f"{shown}: needs at least two samples")
    array = np.array(data)
    if np.any(np.diff(array[:, 0]) <= 0):
        raise ConfigError(f"{shown}: the times t must increase")
    return array[:, 0], array[:, 1:4], (array[:, 4:6] if width == 6 else None)


def _series(file: str, folder: Path, entry: str, command: str, table) -> Series:
    table = _table(file, entry, table)
    refuse_unknown(file, f"{entry}.", table, SERIES_KEYS)
    if command != "gait":
        raise entry_error(file, entry, "a measured series applies to a gait experiment (open loop), not to follow")
    for key in SERIES_KEYS:
        if key not in table:
            raise entry_error(file, f"{entry}.{key}", "missing (a series has file, sigma_m and sigma_rad)")
    if not isinstance(table["file"], str):
        raise entry_error(file, f"{entry}.file", "a path to a .csv file (relative to the TARGETS file)")
    path = folder / table["file"]
    t, pose, encoders = read_series(path, f"{file}: {entry}.file {table['file']}")
    sigma_m = number(file, f"{entry}.sigma_m", table["sigma_m"], positive=True)
    sigma_rad = number(file, f"{entry}.sigma_rad", table["sigma_rad"], positive=True)
    return Series(str(path), t, pose, sigma_m, sigma_rad, encoders)


def _check_name(file: str, entry: str, name: str, whose: str, names: str) -> None:
    """Refuse a name that could not name a file: letters, digits, '_', '-' and '.', not leading."""
    if not NAME.fullmatch(name) or name.startswith("."):
        raise entry_error(file, entry, f"{whose} name is letters, digits, '_', '-' and '.' (it names {names})")


def _experiment(file: str, folder: Path, name: str, table) -> Experiment:
    entry = f"experiments.{name}"
    _check_name(file, entry, name, "an experiment's", "files")
    table = _table(file, entry, table)
    refuse_unknown(file, f"{entry}.", table, EXPERIMENT_KEYS)
    command = one_of(file, f"{entry}.command", table.get("command"), COMMANDS)
    held_out = table.get("held_out", False)
    if not isinstance(held_out, bool):
        raise entry_error(file, f"{entry}.held_out", f"{held_out!r}: true or false")
    dotted = _overrides(file, f"{entry}.set", _table(file, f"{entry}.set", table.get("set", {})))
    metrics = _table(file, f"{entry}.metrics", table.get("metrics", {}))
    targets = tuple(_target(file, f"{entry}.metrics.{m}", command, m, v) for m, v in metrics.items())
    series = _series(file, folder, f"{entry}.series", command, table["series"]) if "series" in table else None
    if not targets and series is None:
        raise entry_error(file, entry, "has no measured metrics and no series")
    return Experiment(name, command, held_out, dotted, targets, series)


def _hypothesis(file: str, name: str, table, common: tuple[Free, ...], base: dict) -> Hypothesis:
    entry = f"hypotheses.{name}"
    _check_name(file, entry, name, "a hypothesis's", "a folder")
    table = _table(file, entry, table)
    refuse_unknown(file, f"{entry}.", table, HYPOTHESIS_KEYS)
    free_table = _table(file, f"{entry}.free", table.get("free", {}))
    free = tuple(_free(file, path, v, f"{entry}.free.{path}") for path, v in free_table.items())
    for f in free:
        if f.path in base or f.path in {c.path for c in common}:
            where = "base" if f.path in base else "the common free parameters"
            raise entry_error(file, f"{entry}.free.{f.path}", f"is also in {where}")
    if not common + free:
        raise entry_error(file, f"{entry}.free", "the hypothesis and the common [free] name no free parameter")
    return Hypothesis(name, free)


def _check_points(spec: TargetsSpec) -> None:
    """Every evaluation's parameters at the start and at both bounds resolve, and suit their experiment."""
    name, free = spec.file, spec.free
    for experiment in spec.experiments:
        for point in ([f.start for f in free], [f.low for f in free], [f.high for f in free]):
            try:
                params = config.load(spec.preset, dotted=spec.dotted(experiment, point))
            except ConfigError as exc:
                at = json.dumps(dict(zip([f.path for f in free], point)))
                raise ConfigError(f"{name}: experiments.{experiment.name} at {at}: {exc}") from None
            if experiment.steady and params.gait.cycles < STEADY_CYCLES:
                metric = next(t.metric for t in experiment.targets if t.metric.startswith("steady."))
                raise entry_error(
                    name,
                    f"experiments.{experiment.name}.metrics.{metric}",
                    f"a steady metric needs a run of at least {STEADY_CYCLES} cycles (steadiness is judged on the "
                    f"last {STEADY_CYCLES}), and gait.cycles = {params.gait.cycles}",
                )
            series = experiment.series
            duration = params.gait.cycles * params.gait.period_s
            if series is not None and series.encoders is not None and plant_kind(params.gait.plant).motors:
                raise entry_error(
                    name,
                    f"experiments.{experiment.name}.series",
                    "encoder angles drive the analytic model's joints; the twin's joints are driven by its "
                    'motors (plant = "analytic")',
                )
            if series is not None and series.encoders is None and series.t[-1] - series.t[0] > duration + 1e-9:
                raise entry_error(
                    name,
                    f"experiments.{experiment.name}.series",
                    f"spans {series.t[-1] - series.t[0]:g} s, but the gait runs {duration:g} s "
                    "(gait.cycles x gait.period_s); set more cycles",
                )


def load_targets(file: str | Path, plant: str | None = None) -> TargetsSpec:
    """Read and check a TARGETS.toml (``plant``: --plant, which overrides the file's); every evaluation's
    parameters at the start and at both bounds are resolved here, so that a bad value fails before any run."""
    name = str(file)
    text, table = read_toml_input(Path(file), "TARGETS")
    refuse_unknown(name, "", table, TOP_LEVEL)
    preset = one_of(name, "preset", table.get("preset", config.DEFAULT_PRESET), config.preset_names())
    plant = plant or table.get("plant")
    if plant is not None:
        one_of(name, "plant", plant, tuple(PLANTS))
    loss = one_of(name, "loss", table.get("loss", "linear"), LOSSES)
    f_scale = number(name, "f_scale", table.get("f_scale", 1.0), positive=True)
    max_evaluations = whole_number(name, "max_evaluations", table.get("max_evaluations", 200), 1, 100_000)
    diff_step = number(name, "diff_step", table.get("diff_step", 1e-3), positive=True)
    if diff_step > 0.1:
        raise entry_error(
            name, "diff_step", f"{diff_step:g}: the finite-difference step is a fraction of each range, <= 0.1"
        )
    starts = whole_number(name, "starts", table.get("starts", 1), 1, 1000)
    seed = whole_number(name, "seed", table.get("seed", 0), 0)
    base = _overrides(name, "base", _table(name, "base", table.get("base", {})))
    free_table = _table(name, "free", table.get("free", {}))
    hypotheses_table = _table(name, "hypotheses", table.get("hypotheses", {}))
    if not free_table and not hypotheses_table:
        raise entry_error(name, "free", 'name at least one free parameter ([free."hydro.C_D"] low, high, start)')
    free = tuple(_free(name, path, v) for path, v in free_table.items())
    for f in free:
        if f.path in base:
            raise entry_error(name, f"free.{f.path}", "is also in base")
    if len(hypotheses_table) == 1:
        raise entry_error(name, "hypotheses", "name at least two hypotheses to compare (or put one's in [free])")
    hypotheses = tuple(_hypothesis(name, n, v, free, base) for n, v in hypotheses_table.items())
    experiments_table = _table(name, "experiments", table.get("experiments", {}))
    folder = Path(file).parent
    experiments = tuple(_experiment(name, folder, n, v) for n, v in experiments_table.items())
    spec = TargetsSpec(
        name,
        preset,
        plant,
        loss,
        f_scale,
        max_evaluations,
        diff_step,
        starts,
        seed,
        base,
        free,
        experiments,
        text,
        hypotheses,
    )
    if not spec.fitted_on:
        raise entry_error(name, "experiments", "every experiment is held out; at least one must be fitted")
    for fit in [spec.under(h) for h in hypotheses] or [spec]:
        _check_points(fit)
    return spec
