"""An optimisation's definition (SPEC.toml): the plant, the objective, the gait family searched, the budget,
the fixed overrides every evaluation shares, the free period and the limits; validated before anything runs."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controllers.gaits import SHAPE_PARAMETERS
from controllers.shape_space import commandable_limit, gait_peak
from purcell_twin.optimise.admissible import refused
from purcell_twin.optimise.families import family as gait_family
from purcell_twin.optimise.families import once_per_period, start_rows
from purcell_twin.runs.plants import PLANTS
from purcell_twin.settings import config
from purcell_twin.settings.input_files import read_toml_input
from purcell_twin.settings.params import Params
from purcell_twin.settings.spec_entries import (
    entry_error,
    number,
    one_of,
    parameter_meta,
    refuse_unknown,
    table,
    whole_number,
)
from twin.errors import ConfigError

OBJECTIVES = ("speed", "cost_of_transport", "distance_per_cycle", "turn_left", "turn_right")
TURN_OBJECTIVES = ("turn_left", "turn_right")  # the largest turn per cycle in one sense: the turn is the objective
FAMILIES = ("fourier", "square", "circle")
TOP_LEVEL = {
    "preset",
    "plant",
    "objective",
    "family",
    "harmonics",
    "max_evaluations",
    "seed",
    "min_duration_s",
    "fixed",
    "free",
    "limits",
    "start",
}
LIMITS = {"speed_min_mps", "speed_max_mps", "net_rotation_per_cycle_rad", "rotation_tolerance_rad", "amplitude_max_rad"}
# the gait the family and the plant choose: a [fixed] override of one of them would be overwritten
CHOSEN = (
    "gait.kind",
    "gait.fourier",
    "gait.corners",
    "gait.amplitude_rad",
    "gait.ellipse_ratio",
    "gait.direction",
    "gait.cycles",
    "gait.plant",
)
MIN_TOLERANCE_RAD, MAX_TOLERANCE_RAD = 1e-5, 1.0  # of the turn per cycle
MIN_AMPLITUDE_RAD = 0.05  # limits.amplitude_max_rad: below it no gait swims measurably
MAX_SPEED_MPS = 1.0  # limits.speed_min_mps and speed_max_mps: ten times the fastest gait the motors drive
EVALUATIONS_PER_COORDINATE = 4  # the least budget: a first generation and a Nelder-Mead simplex
MAX_HARMONICS = 8
# a [[start]] gait's own entries: what draws its loop (the plant, the cycles and the family's choices are the SPEC's)
START_COMMON = {"kind", "direction", "period_s"}
START_ENTRIES = START_COMMON | {name for names in SHAPE_PARAMETERS.values() for name in names}
DEFAULT_MIN_DURATION_S = 10.0  # each evaluation at least: its steady second half past the start from rest
POPULATION = 40  # about this many points in differential evolution's generation (at least 5 per coordinate)
GLOBAL_SHARE = 0.75  # of the budget for differential evolution; the rest polishes with Nelder-Mead
DEFAULT_ROTATION_TOLERANCE_RAD = 0.01


@dataclass(frozen=True)
class StartGait:
    """A [[start]] gait as the fourier family's search runs it: its kind as the SPEC gave it, its period (s) and
    its point (the first harmonics' coefficients, rad, within the family's bound)."""

    kind: str
    period_s: float
    point: np.ndarray


@dataclass(frozen=True)
class OptimiseSpec:
    """A checked SPEC: ``period`` is (low, high) s where the period is free, else None (``fixed_period_s``);
    ``rotation`` the turn per cycle (rad) the gait must make and its tolerance (by default 0 +- 0.01 rad: a
    gait goes straight), or None (``net_rotation_per_cycle_rad = "any"``);
    ``bound_rad`` the largest |alpha| a gait may reach (the joint range, or the limits' amplitude_max_rad)."""

    file: str
    preset: str
    plant: str
    objective: str
    family: str
    harmonics: int
    max_evaluations: int
    seed: int
    min_duration_s: float
    fixed: dict
    period: tuple[float, float] | None
    fixed_period_s: float
    control_period_s: float  # the twin runs whole control periods: a free period is a whole number of them
    least_cycles: int  # gait.cycles of the preset: every evaluation runs at least these
    speed_min_mps: float
    speed_max_mps: float | None  # a gait may swim at most this fast (a turn on the spot); None: no cap
    rotation: tuple[float, float] | None
    bound_rad: float
    source: str
    starts: tuple[StartGait, ...] = ()  # [[start]], as the fourier family's points

    def base(self, plant: str | None = None) -> dict:
        """The overrides every evaluation shares: the fixed ones and the plant (``plant``, else the SPEC's)."""
        return {**self.fixed, "gait.plant": plant or self.plant}

    def params(self, plant: str | None = None) -> Params:
        return config.load(self.preset, dotted=self.base(plant))


def _fixed(file: str, entries: dict, preset: str) -> dict:
    """The [fixed] overrides as dotted paths (a nested table such as [fixed.gait] flattened), each checked."""
    dotted = config.flatten(entries)
    for path, value in dotted.items():
        parameter_meta(file, f"fixed.{path}", path)
        if path in CHOSEN:
            why = "the top-level `plant`" if path == "gait.plant" else "the family searched"
            if path == "gait.cycles":
                why = "min_duration_s"
            raise entry_error(file, f"fixed.{path}", f"is chosen by {why}, not fixed")
        try:
            config.load(preset, dotted={path: value})
        except ConfigError as exc:
            raise entry_error(file, f"fixed.{path}", str(exc)) from None
    try:
        config.load(preset, dotted=dotted)
    except ConfigError as exc:
        raise entry_error(file, "fixed", str(exc)) from None
    return dotted


def _period(file: str, free: dict, fixed: dict) -> tuple[float, float] | None:
    refuse_unknown(file, "free.", free, {"period_s"})
    if "period_s" not in free:
        return None
    if "gait.period_s" in fixed:
        raise entry_error(file, "free.period_s", 'the period is fixed ("gait.period_s" in [fixed]); give one')
    entry = "free.period_s"
    bounds = table(file, entry, free["period_s"])
    refuse_unknown(file, f"{entry}.", bounds, {"low", "high"})
    for key in ("low", "high"):
        if key not in bounds:
            raise entry_error(file, f"{entry}.{key}", "missing (the free period has low and high)")
    low, high = (number(file, f"{entry}.{k}", bounds[k]) for k in ("low", "high"))
    meta = parameter_meta(file, entry, "gait.period_s")
    if not (meta["lo"] <= low < high <= meta["hi"]):
        raise entry_error(
            file,
            entry,
            f"[{low:g}, {high:g}] s: needs low < high within gait.period_s's [{meta['lo']:g}, {meta['hi']:g}] s",
        )
    return low, high


def _limits(
    file: str, limits: dict, joint_range_rad: float, turning: bool
) -> tuple[float, float | None, tuple[float, float] | None, float]:
    """The speed floor, the speed cap (None: none), the turn per cycle a gait must make (with its tolerance; None
    for any) and the amplitude bound; with a turn objective (``turning``) the turn is what is searched, so no turn
    limit applies."""
    refuse_unknown(file, "limits.", limits, LIMITS)
    if turning and limits.get("net_rotation_per_cycle_rad", "any") != "any":
        raise entry_error(
            file, "limits.net_rotation_per_cycle_rad", 'a turn objective searches the turn itself: leave it "any"'
        )
    speed_min = number(file, "limits.speed_min_mps", limits.get("speed_min_mps", 0.0))
    if speed_min < 0:
        raise entry_error(file, "limits.speed_min_mps", f"{speed_min:g}: a speed, >= 0 m/s")
    if speed_min > MAX_SPEED_MPS:
        raise entry_error(file, "limits.speed_min_mps", f"{speed_min:g}: at most {MAX_SPEED_MPS:g} m/s")
    speed_max = None
    if "speed_max_mps" in limits:
        speed_max = number(file, "limits.speed_max_mps", limits["speed_max_mps"])
        if not speed_min < speed_max <= MAX_SPEED_MPS:  # the floor is >= 0 by now
            raise entry_error(
                file,
                "limits.speed_max_mps",
                f"{speed_max:g}: a speed above limits.speed_min_mps ({speed_min:g}) and at most {MAX_SPEED_MPS:g} m/s",
            )
    rotation = None
    turn_entry = limits.get("net_rotation_per_cycle_rad", "any" if turning else 0.0)
    if turn_entry != "any":
        entry = "limits.net_rotation_per_cycle_rad"
        if isinstance(turn_entry, str):
            raise entry_error(file, entry, f'{turn_entry!r}: a number in [-3, 3] rad per cycle, or "any"')
        turn = number(file, entry, turn_entry)
        tol = number(
            file, "limits.rotation_tolerance_rad", limits.get("rotation_tolerance_rad", DEFAULT_ROTATION_TOLERANCE_RAD)
        )
        if not MIN_TOLERANCE_RAD <= tol <= MAX_TOLERANCE_RAD:
            raise entry_error(
                file,
                "limits.rotation_tolerance_rad",
                f"{tol:g} rad: within [{MIN_TOLERANCE_RAD:g}, {MAX_TOLERANCE_RAD:g}] rad per cycle",
            )
        if abs(turn) > 3.0:
            raise entry_error(file, entry, f"{turn:g} rad: within [-3, 3] per cycle")
        rotation = (turn, tol)
    elif "rotation_tolerance_rad" in limits:
        raise entry_error(file, "limits.rotation_tolerance_rad", 'applies to a turn, not net_rotation = "any"')
    bound = number(file, "limits.amplitude_max_rad", limits.get("amplitude_max_rad", joint_range_rad))
    if not MIN_AMPLITUDE_RAD <= bound <= joint_range_rad + 1e-12:
        raise entry_error(
            file,
            "limits.amplitude_max_rad",
            f"{bound:g} rad: within [{MIN_AMPLITUDE_RAD:g}, {joint_range_rad:.4f}] rad, the joint range "
            "(geometry.joint_limit_rad less the joint zero offsets)",
        )
    return speed_min, speed_max, rotation, bound


def first_generation(dimension: int, budget: int) -> int:
    """How many points differential evolution's first generation holds, for ``dimension`` coordinates and a
    ``budget`` of evaluations: about POPULATION, at least 5 and a whole number per coordinate."""
    per_coordinate = max(1, min(math.ceil(POPULATION / dimension), int(GLOBAL_SHARE * budget) // dimension))
    return max(5, per_coordinate * dimension)


def _starts(
    file: str,
    entries,
    preset: str,
    base: dict,
    period: tuple[float, float] | None,
    harmonics: int,
    bound_rad: float,
    control_period_s: float,
    room: int,
) -> tuple[StartGait, ...]:
    """The [[start]] gaits as the search runs them, each checked: its entries gait parameters that draw a loop (its
    period where, and only where, the period is free, within its range), the gait within the amplitude bound,
    and its first ``harmonics`` terms a gait the search admits (a loop traversed once per period, winding once,
    on a plant without motors no faster than they go); no more of them than the first generation holds.
    ``base``: the fixed overrides and the plant."""
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise entry_error(file, "start", "expected tables ([[start]] with a gait's entries)")
    if len(entries) > room:
        why = f"{len(entries)} gaits: at most {room} (the first generation's {room + 2} less the best square's two)"
        raise entry_error(file, "start", why)
    fourier, starts = gait_family("fourier", bound_rad, harmonics), []
    for i, entry in enumerate(entries, start=1):
        name = f"start[{i}]"
        refuse_unknown(file, f"{name}.", entry, START_ENTRIES)
        if "kind" not in entry:
            raise entry_error(file, f"{name}.kind", "missing (the gait kind that draws the loop, as gait.kind)")
        if not isinstance(entry["kind"], str):
            raise entry_error(file, f"{name}.kind", f"{entry['kind']!r}: one of {', '.join(SHAPE_PARAMETERS)}")
        if entry["kind"] in SHAPE_PARAMETERS:
            own = START_COMMON | set(SHAPE_PARAMETERS[entry["kind"]])
            extra = sorted(set(entry) - own)
            if extra:
                why = f"does not apply to a {entry['kind']} gait (its entries: {', '.join(sorted(own))})"
                raise entry_error(file, f"{name}.{extra[0]}", why)
        _start_period(file, name, entry, period, control_period_s)
        dotted = {f"gait.{key}": value for key, value in entry.items()}
        try:
            gait = config.load(preset, dotted={**base, **dotted}).gait
        except ConfigError as exc:
            raise entry_error(file, name, str(exc)) from None
        peak = gait_peak(gait.kind, gait.amplitude_rad, gait.corners, gait.ellipse_ratio, gait.fourier)
        if peak > bound_rad + 1e-12:
            why = f"its loop reaches {peak:.4g} rad, beyond the amplitude bound {bound_rad:.4g}"
            raise entry_error(file, name, why)
        x = start_rows(preset, {**base, **dotted}, harmonics).T.reshape(-1)
        if not np.allclose(once_per_period(x), x, rtol=0.0, atol=1e-9):
            why = f"as {harmonics} harmonic(s) a higher harmonic outweighs the first: a loop traversed more than once"
            raise entry_error(file, name, why + " per period, which the search refuses")
        box = fourier.describe(x)  # the coefficients as the search runs them, within the bound
        beyond = next((k for k, v in box.items() if abs(v) > bound_rad + 1e-12), None)
        if beyond is not None:  # the search's box holds each coefficient within the bound
            why = f"as {harmonics} harmonic(s) its {beyond} is {box[beyond]:.4g} rad, beyond the search's "
            why += f"+-{bound_rad:.4g} for every coefficient"
            raise entry_error(file, name, why)
        try:
            refusal = refused(config.load(preset, dotted={**base, **dotted, **fourier.overrides(x)}))
        except ConfigError as exc:
            raise entry_error(file, name, f"as {harmonics} harmonic(s): {exc}") from None
        if refusal is not None:
            raise entry_error(file, name, f"as {harmonics} harmonic(s) {refusal[0]}, which the search refuses")
        starts.append(StartGait(kind=entry["kind"], period_s=gait.period_s, point=fourier.repaired(x)))
    return tuple(starts)


def _start_period(
    file: str, name: str, entry: dict, period: tuple[float, float] | None, control_period_s: float
) -> None:
    """A start's period_s: given where the period is free (within its range, a whole number of control periods, as
    the search's periods are), not given where it is fixed."""
    if period is None:
        if "period_s" in entry:
            raise entry_error(file, f"{name}.period_s", "applies where the period is free ([free.period_s])")
        return
    low, high = period
    if "period_s" not in entry:
        raise entry_error(file, f"{name}.period_s", f"missing (the period is free: a period in [{low:g}, {high:g}] s)")
    given = number(file, f"{name}.period_s", entry["period_s"])
    if not low <= given <= high:
        raise entry_error(file, f"{name}.period_s", f"{given:g} s: within the free period's [{low:g}, {high:g}] s")
    periods = given / control_period_s
    if abs(periods - round(periods)) > 1e-9:
        whole = f"{math.floor(periods) * control_period_s:g} or {math.ceil(periods) * control_period_s:g} s"
        why = f"{given:g} s: a whole number of control periods ({control_period_s:g} s), e.g. {whole}"
        raise entry_error(file, f"{name}.period_s", why)


def load_spec(file: str | Path) -> OptimiseSpec:
    """Read and check a SPEC.toml; the fixed overrides are resolved here, so that a bad value fails before any
    run."""
    name = str(file)
    text, top = read_toml_input(Path(file), "SPEC")
    refuse_unknown(name, "", top, TOP_LEVEL)
    preset = one_of(name, "preset", top.get("preset", config.DEFAULT_PRESET), config.preset_names())
    plant = one_of(name, "plant", top.get("plant", "twin"), tuple(PLANTS))
    objective = one_of(name, "objective", top.get("objective", "speed"), OBJECTIVES)
    if objective == "cost_of_transport" and plant != "twin":
        raise entry_error(
            name, "objective", "cost_of_transport needs the motors' energy, which only the twin models; plant = twin"
        )
    family = one_of(name, "family", top.get("family", "fourier"), FAMILIES)
    if "harmonics" in top and family != "fourier":
        raise entry_error(name, "harmonics", f"applies to the fourier family, and the family is {family}")
    harmonics = whole_number(name, "harmonics", top.get("harmonics", 2), 1, MAX_HARMONICS)
    max_evaluations = whole_number(name, "max_evaluations", top.get("max_evaluations", 2000), 1, 1_000_000)
    seed = whole_number(name, "seed", top.get("seed", 0), 0)
    min_duration_s = number(name, "min_duration_s", top.get("min_duration_s", DEFAULT_MIN_DURATION_S), positive=True)
    if min_duration_s > 600:
        raise entry_error(name, "min_duration_s", f"{min_duration_s:g} s: at most 600 s per evaluation")
    fixed = _fixed(name, table(name, "fixed", top.get("fixed", {})), preset)
    period = _period(name, table(name, "free", top.get("free", {})), fixed)
    if objective == "distance_per_cycle" and period is not None:
        raise entry_error(
            name,
            "objective",
            "distance_per_cycle with the period free: a longer period is not a better gait; fix the period "
            '([fixed] "gait.period_s"), or use speed',
        )
    if objective in TURN_OBJECTIVES and period is not None:
        raise entry_error(
            name, "objective", f'{objective} is a turn per cycle: fix the period ([fixed] "gait.period_s")'
        )
    dimension = len(gait_family(family, 1.0, harmonics).coordinates) + (period is not None)
    least = EVALUATIONS_PER_COORDINATE * dimension
    if max_evaluations < least:
        raise entry_error(
            name,
            "max_evaluations",
            f"{max_evaluations}: at least {least} for {dimension} coordinates ({EVALUATIONS_PER_COORDINATE} each: "
            "a first generation and a Nelder-Mead simplex)",
        )
    params = config.load(preset, dotted=fixed)
    limits = table(name, "limits", top.get("limits", {}))
    speed_min, speed_max, rotation, bound = _limits(
        name, limits, commandable_limit(params), objective in TURN_OBJECTIVES
    )
    starts: tuple[StartGait, ...] = ()
    if "start" in top:
        if family != "fourier":
            raise entry_error(name, "start", f"applies to the fourier family, and the family is {family}")
        room = first_generation(dimension, max_evaluations) - 2  # the best square's two seeds come first
        base = {**fixed, "gait.plant": plant}
        control = params.pd.period_s
        starts = _starts(name, top["start"], preset, base, period, harmonics, bound, control, room)
    return OptimiseSpec(
        file=name,
        preset=preset,
        plant=plant,
        objective=objective,
        family=family,
        harmonics=harmonics,
        max_evaluations=max_evaluations,
        seed=seed,
        min_duration_s=min_duration_s,
        fixed=fixed,
        period=period,
        fixed_period_s=params.gait.period_s,
        control_period_s=params.pd.period_s,
        least_cycles=params.gait.cycles,
        speed_min_mps=speed_min,
        speed_max_mps=speed_max,
        rotation=rotation,
        bound_rad=bound,
        source=text,
        starts=starts,
    )
