"""The commands a parameter set can be run as, by name, and the one evaluator: ``evaluate(command, params)``
runs a command as a pure function of its resolved parameters and returns its JSON summary; ``run`` also
returns what it recorded. The CLI, sweep, calibrate and reproduce run commands through these."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, overload

from purcell_twin.settings.params import Params
from twin.errors import ConfigError, SimulationDiverged

if TYPE_CHECKING:  # each command's module loads only when it runs
    from purcell_twin.runs.compare import CompareSummary
    from purcell_twin.runs.follow_run import FollowSummary
    from purcell_twin.runs.gait_runs import GaitSummary
    from purcell_twin.runs.motor_tuning import MotorSummary
    from twin.trajectory import Trajectory


def _gait(params: Params, **options) -> tuple[GaitSummary, Trajectory]:
    from purcell_twin.runs.gait_runs import run_gait  # lazy: each command loads only what it runs

    return run_gait(params, **options)


def _follow(params: Params, **options) -> tuple[FollowSummary, dict]:
    from purcell_twin.runs.follow_run import run_follow  # lazy

    return run_follow(params, **options)


def _compare(params: Params, **options) -> tuple[CompareSummary, tuple[Trajectory, Trajectory]]:
    from purcell_twin.runs.compare import compare  # lazy

    summary, twin, analytic = compare(params, **options)
    return summary, (twin, analytic)


def _motor(params: Params, **options) -> tuple[MotorSummary, tuple[dict, Params]]:
    from purcell_twin.runs.motor_tuning import run_motor  # lazy

    summary, series, tuned = run_motor(params, **options)
    return summary, (series, tuned)


@dataclass(frozen=True)
class Command:
    """A command: ``run(params, **options)`` gives its summary and record; ``plant_path`` is the parameter
    that chooses its plant (None: it runs on the twin, or on both); ``unread`` the parameter sections it
    never reads (a sweep over one would repeat one run)."""

    name: str
    run: Callable[..., tuple[Any, Any]]
    plant_path: str | None
    unread: tuple[str, ...]


COMMANDS = {
    "gait": Command("gait", _gait, "gait.plant", ("follow", "mocap")),
    "follow": Command("follow", _follow, "follow.plant", ("gait",)),
    "compare": Command("compare", _compare, None, ("follow", "mocap")),
    "motor": Command("motor", _motor, None, ("follow", "mocap")),
}


def command(name: str) -> Command:
    try:
        return COMMANDS[name]
    except KeyError:
        raise ConfigError(f"command {name!r}: expected one of {', '.join(COMMANDS)}") from None


@overload
def run(name: Literal["gait"], params: Params, **options) -> tuple[GaitSummary, Trajectory]: ...
@overload
def run(name: Literal["follow"], params: Params, **options) -> tuple[FollowSummary, dict]: ...
@overload
def run(
    name: Literal["compare"], params: Params, **options
) -> tuple[CompareSummary, tuple[Trajectory, Trajectory]]: ...
@overload
def run(name: Literal["motor"], params: Params, **options) -> tuple[MotorSummary, tuple[dict, Params]]: ...
@overload
def run(name: str, params: Params, **options) -> tuple[Any, Any]: ...
def run(name: str, params: Params, **options) -> tuple[Any, Any]:
    """Run the command ``name`` on ``params``: its typed JSON summary (a dict of the keys its type names)
    and what it recorded."""
    return command(name).run(params, **options)


def guarded(run: Callable[[], dict]) -> dict:
    """``run()``'s entries under a status and an error, timed (``wall_time_s``): ``completed`` (or the status
    ``run`` gives), or ``diverged`` or ``failed`` with the error. A run that fails is a result, not an exception,
    so that a sweep, a fit or a search goes on; Ctrl-C and SIGTERM still stop it."""
    start = time.perf_counter()
    result: dict = {"status": "completed", "error": None}
    try:
        result.update(run())
    except SimulationDiverged as exc:
        result.update(status="diverged", error=str(exc))
    except ConfigError as exc:
        result.update(status="failed", error=str(exc))
    except Exception as exc:  # whatever failed in one run is recorded with it
        result.update(status="failed", error=f"{type(exc).__name__}: {exc}")
    result["wall_time_s"] = time.perf_counter() - start
    return result


def evaluate(name: str, params: Params) -> dict:
    """The JSON summary of the command ``name`` run on ``params``: a pure function of them."""
    return dict(run(name, params)[0])


def metrics(summary: dict, prefix: str = "") -> dict:
    """The summary's scalars (numbers, flags, strings), nested tables flattened to dotted names; lists (per
    cycle, events) and the resolved parameters are left out."""
    out: dict = {}
    for key, value in summary.items():
        if key == "params" or isinstance(value, list):
            continue
        if isinstance(value, dict):
            out.update(metrics(value, f"{prefix}{key}."))
        elif value is None or isinstance(value, bool | int | float | str):
            out[f"{prefix}{key}"] = value
    return out
