"""Gait design on the twin, with ``purcell-twin optimise``: the fastest gait (examples/optimise/fastest/), the
most efficient at least as fast as the follower's translation primitive (examples/optimise/efficient/), the
fastest at the follower's period found on the analytic model and re-run on the twin (examples/optimise/analytic/), the
largest turns per cycle either way at the follower's period (examples/optimise/turn_left/, turn_right/), the fastest
straight loop against the best square at fixed periods (examples/optimise/periods/), the front
of cost of transport against speed for the Fourier, square and circle families (examples/optimise/front/), and the
follower's steering family (examples/steering/: family.toml, the gaits that turn -0.3 .. 0.3 rad per cycle, each
the fastest that turns so much), and steering's rotations on the spot (examples/turns/turns.toml: per sense, the
loop that turns the most per cycle swimming at most 1 cm/s). With ``--write README.md`` the README's tables, read
from the JSON these write, replace the blocks between the markers; ``--tables-only`` rewrites them from the results
already there."""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import tomllib
from pathlib import Path

import numpy as np
import tomli_w
from readme_block import add_write_option, replace_block
from scipy.optimize import brentq

from purcell_twin import cli
from purcell_twin.optimise.families import searched_rows
from purcell_twin.optimise.loops import blended, mirrored
from purcell_twin.optimise.search import cycles_for, evaluate_gait, objective_figure
from purcell_twin.optimise.spec import DEFAULT_MIN_DURATION_S, load_spec
from purcell_twin.optimise.study import optimise
from purcell_twin.output import figures, outputs
from purcell_twin.settings import config

ROOT = Path(__file__).parents[1]
OPTIMISE = ROOT / "examples" / "optimise"
STEERING = ROOT / "examples" / "steering"
TURNS_RAD = (-0.3, -0.2, -0.1, -0.05, 0.0, 0.05, 0.1, 0.2, 0.3)  # per cycle
PERIODS_S = (2.0, 1.0, 0.7, 0.5)  # the fixed periods at which the fastest straight loop meets the best square
FRONT_SPEEDS_MPS = (0.02, 0.05, 0.10)  # the speed_min_mps of the front's points
FRONT_FAMILIES = ("fourier", "circle")  # each run's baseline is the square's point
BUDGET = {"fourier": 500, "circle": 200}  # evaluations per point of the front, the periods and the steering family
HARMONICS = 3  # two harmonics could not match the square's speed (0.98x in 2000 evaluations); three pass it
ROTATION_TOLERANCE_RAD = 0.01
COMMANDS = ("fastest", "fastest_twice_the_voltage", "efficient", "analytic", "turn_left", "turn_right")  # SPECs
PARTS = (*COMMANDS, "periods", "front", "steering", "turns")
TURNS = ROOT / "examples" / "turns"  # steering's rotations on the spot
TURN_SPEED_CAP_MPS = 0.01  # a rotation on the spot swims at most this: 1.5 cm a cycle at 1.5 s
TURN_BUDGET = 1500  # evaluations per sense
# the physics step of the fastest and the most efficient gaits (in their SPECs), the periods and the front: at the
# default 2.5 ms a fast gait's speed is 2 % short, and a slow gait's cost of transport 1.9 %, of their values at a five
# times finer step; at 1 ms both agree within 1 %. The steering family's slow gaits run at the default step, as the
# follower runs them (each check says how far it holds).
FINE_STEP = {"sim.timestep_s": 0.001}


def translation_speed_mps() -> float:
    """The follower's translation primitive on the twin: the square of follow.amplitude_rad at follow.period_s."""
    f = config.load().follow
    cycles = cycles_for(f.period_s, DEFAULT_MIN_DURATION_S, config.load().gait.cycles)
    dotted = {"gait.plant": "twin", "gait.kind": "square", "gait.amplitude_rad": f.amplitude_rad}
    dotted |= {"gait.period_s": f.period_s, "gait.cycles": cycles}
    result = evaluate_gait(config.DEFAULT_PRESET, dotted)
    return result["figures"]["speed_mps"]


def spec_text(lines: dict, sections: dict) -> str:
    return tomli_w.dumps({**lines, **sections})


def write_efficient_spec() -> None:
    """examples/optimise/efficient.toml, its speed_min_mps the translation primitive's speed as measured now."""
    speed = translation_speed_mps()
    head = (
        "# The most efficient gait at least as fast as the follower's translation primitive (the square of\n"
        f"# follow.amplitude_rad at follow.period_s swims {100 * speed:.2f} cm/s on the twin; written by\n"
        "# scripts/gait_design.py efficient).\n"
    )
    top = {"plant": "twin", "objective": "cost_of_transport", "family": "fourier", "harmonics": HARMONICS}
    top |= {"max_evaluations": 2000, "seed": 0}
    sections = {"fixed": FINE_STEP, "free": {"period_s": {"low": 0.3, "high": 4.0}}}
    sections["limits"] = {"speed_min_mps": round(speed, 4)}
    (OPTIMISE / "efficient.toml").write_text(head + spec_text(top, sections))


def run_command(name: str, workers: int | None) -> None:
    """``purcell-twin optimise examples/optimise/NAME.toml --out examples/optimise/NAME --force``, from the
    repository's root with relative paths (so that the report names no folder of this machine)."""
    os.chdir(ROOT)
    argv = ["optimise", f"examples/optimise/{name}.toml", "--out", f"examples/optimise/{name}", "--force"]
    if cli.main(argv + (["--workers", str(workers)] if workers else [])) != 0:
        raise SystemExit(f"optimise {name} failed")


def _optimise(text: str, workers: int, baseline: bool = True) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "spec.toml"
        path.write_text(text)
        return optimise(load_spec(path), workers, baseline=baseline)["summary"]


def largest_change(check: dict | None) -> float | None:
    """The largest relative change (absolute) of a checked gait's figures at the five times finer step."""
    changes = None if check is None else check["finer_timestep"]["relative_change"]
    values = [abs(v) for v in (changes or {}).values() if v is not None]
    return max(values) if values else None


def front(workers: int) -> dict:
    """Per speed_min_mps, the least cost of transport of each family (its twin figures at the optimum)."""
    rows = []
    for speed in FRONT_SPEEDS_MPS:
        for name in FRONT_FAMILIES:
            top = {"plant": "twin", "objective": "cost_of_transport", "family": name}
            if name == "fourier":
                top["harmonics"] = HARMONICS
            top |= {"max_evaluations": BUDGET[name], "seed": 0}
            sections = {"fixed": FINE_STEP, "free": {"period_s": {"low": 0.3, "high": 4.0}}}
            limits = {"speed_min_mps": speed}
            s = _optimise(spec_text(top, {**sections, "limits": limits}), workers, baseline=name == "fourier")
            families = {name: (s["twin"], s["optimum"], s["checks"]["optimum"])}
            if name == "fourier":
                families["square"] = (s["baseline"], s["baseline"], s["checks"]["baseline"])
            for fam, (twin, point, check) in families.items():
                row = {"speed_min_mps": speed, "family": fam, "period_s": point["period_s"], **(twin or {})}
                rows.append(row | {"finer_step_change": largest_change(check)})
                print(f"front: {fam} at >= {speed} m/s: {twin}", flush=True)
    return {"rows": rows}


def turn_optimum(name: str) -> np.ndarray:
    """The Fourier rows of the optimum of examples/optimise/NAME/ (turn_left or turn_right)."""
    return np.array(tomllib.loads((OPTIMISE / name / "optimum.toml").read_text())["gait"]["fourier"])


def extremes() -> dict[float, list[np.ndarray]]:
    """Per sense (+1 left, -1 right), the loops turning farthest that way: the turn optimum of that sense and the
    mirror image of the other sense's (which, for a symmetric swimmer, turns as far the other way)."""
    left, right = turn_optimum("turn_left"), turn_optimum("turn_right")
    return {1.0: [left, mirrored(right)], -1.0: [right, mirrored(left)]}


SHARES = np.linspace(0.1, 1.0, 10)  # the blend's shares tried for a bracket of the turn
OFFSETS_RAD = np.linspace(-0.6, 0.6, 13)  # the diagonal offsets of the straight gait's mean tried likewise


def _figures(rows: np.ndarray, bound_rad: float) -> tuple[float | None, float | None]:
    """The turn per cycle (rad) and speed (m/s) of a three-harmonic loop (repaired into the bound) at the
    follower's period on the twin, as a search evaluates it; None for a refused or failed gait."""
    f = config.load().follow
    cycles = cycles_for(f.period_s, DEFAULT_MIN_DURATION_S, config.load().gait.cycles)
    dotted = {"gait.plant": "twin", "gait.kind": "fourier", "gait.direction": "ccw", "gait.period_s": f.period_s}
    dotted |= {"gait.fourier": searched_rows(rows, bound_rad).tolist(), "gait.cycles": cycles}
    figures = evaluate_gait(config.DEFAULT_PRESET, dotted)["figures"]
    return (None, None) if figures is None else (figures["net_rotation_per_cycle_rad"], figures["speed_mps"])


def on_turn(make, values: np.ndarray, turn: float, bound_rad: float) -> np.ndarray | None:
    """The loop ``make(v)`` that turns ``turn`` per cycle: the first neighbours of ``values`` (each a gait that
    runs) between which the turn crosses ``turn``, then scipy's brentq between them; None if none crosses, or
    if the root found is a gait that does not run (refused: a blend may be, between two that run)."""
    turns = [_figures(make(v), bound_rad)[0] for v in values]
    for (a, ta), (b, tb) in zip(zip(values, turns), zip(values[1:], turns[1:])):
        if ta is not None and tb is not None and (ta - turn) * (tb - turn) <= 0:

            def miss(v: float) -> float:
                got = _figures(make(v), bound_rad)[0]
                return float("nan") if got is None else got - turn

            try:
                root = searched_rows(make(brentq(miss, a, b, xtol=1e-3)), bound_rad)
            except ValueError:  # a gait between them was refused: no root of a continuous turn there
                continue
            return root if _figures(root, bound_rad)[0] is not None else None
    return None


def start_gaits(turn: float, found: dict[float, np.ndarray], far: dict, bound_rad: float) -> list[np.ndarray]:
    """The loops a search for ``turn`` starts from, each turning ``turn`` per cycle where one is found: the blend of
    the straight gait towards each loop turning farthest that way, and the straight gait with its mean offset
    along the shape-space diagonal (which steers, as the offset square does); with the gait found for the
    nearest smaller turn that way and the mirror image of the gait found for the opposite turn (both found by a
    search, so gaits that run)."""
    if turn == 0.0 or 0.0 not in found:
        return []
    straight, sense = found[0.0], math.copysign(1.0, turn)
    starts = [
        on_turn(lambda share, far=rows: blended(straight, far, share), SHARES, turn, bound_rad) for rows in far[sense]
    ]
    offset = np.zeros_like(straight)
    offset[0] = 1.0
    starts.append(on_turn(lambda c: straight + c * offset, OFFSETS_RAD, turn, bound_rad))
    nearer = [t for t in found if t * sense >= 0 and abs(t) < abs(turn)]
    starts.append(found[max(nearer, key=abs)])
    if -turn in found:
        starts.append(mirrored(found[-turn]))
    return [rows for rows in starts if rows is not None]


def periods(workers: int) -> dict:
    """Per fixed period, the fastest straight three-harmonic loop and the best square (its baseline), on the twin
    at the fastest gait's step, with the time each spends with a motor at its supply voltage and the share of the
    asked range of motion its joints make."""
    rows = []
    for period in PERIODS_S:
        top = {"plant": "twin", "objective": "speed", "family": "fourier", "harmonics": HARMONICS}
        top |= {"max_evaluations": BUDGET["fourier"], "seed": 0}
        s = _optimise(spec_text(top, {"fixed": {**FINE_STEP, "gait.period_s": period}}), workers)
        row = {"period_s": period}
        for name, twin in (("optimum", s["twin"]), ("baseline", s["baseline"])):
            check = s["checks"][name]
            row[name] = {"speed_mps": twin["speed_mps"], "feasible": s[name]["feasible"]}
            row[name]["saturated_fraction"] = None if check is None else check["saturated_fraction"]
            row[name]["swept_share"] = None if check is None else check["swept_share"]
        print(f"periods {period:g} s: {row}", flush=True)
        rows.append(row)
    return {"timestep_s": FINE_STEP["sim.timestep_s"], "rows": rows}


def steering_search(turn: float, starts: list[np.ndarray], workers: int) -> dict:
    """The fastest three-harmonic gait turning ``turn`` per cycle at the follower's period and amplitude bound,
    searched from ``starts`` too, and the offset square found by the same command: the family's entry."""
    f = config.load().follow
    top = {"plant": "twin", "objective": "speed", "family": "fourier", "harmonics": HARMONICS}
    top |= {"max_evaluations": BUDGET["fourier"], "seed": 0}
    limits = {
        "net_rotation_per_cycle_rad": turn,
        "rotation_tolerance_rad": ROTATION_TOLERANCE_RAD,
        "amplitude_max_rad": f.amplitude_rad,
    }
    tables = [{"kind": "fourier", "direction": "ccw", "fourier": rows.tolist()} for rows in starts]
    s = _optimise(spec_text(top, {"fixed": {"gait.period_s": f.period_s}, "limits": limits, "start": tables}), workers)
    print(f"steering {turn:+.2f}: {s['twin']} (offset square {s['baseline']})", flush=True)
    as_run = s["optimum"]["overrides"]
    feasible = s["optimum"]["feasible"] and s["twin"]["speed_mps"] is not None  # a gait of the family, in limits
    return {
        "turn_per_cycle_rad": turn,
        "period_s": f.period_s,
        "fourier": as_run["gait.fourier"],
        "feasible": feasible,
        "starts": len(starts),
        "twin": s["twin"],
        "cycles": as_run["gait.cycles"],
        "twin_default_step": evaluate_gait(config.DEFAULT_PRESET, as_run)["figures"] if feasible else None,
        "finer_timestep_change": s["checks"]["optimum"]["finer_timestep"]["relative_change"],
        "offset_square": {
            k: s["baseline"][k]
            for k in ("amplitude_rad", "offset_rad", "feasible", "speed_mps", "net_rotation_per_cycle_rad")
        },
    }


def between_gaits(turn: float, found: dict[float, np.ndarray], far: dict, bound_rad: float) -> list[np.ndarray]:
    """The loops a second search for ``turn`` starts from: the gait found for it, and the blend, turning ``turn``,
    of the gaits found for the nearest turns either side of it that way (beyond the family's largest, each loop
    turning farthest that way)."""
    sense = math.copysign(1.0, turn)
    inner = max((t for t in found if t * sense >= 0 and abs(t) < abs(turn)), key=abs)
    outer = [t for t in found if t * sense > abs(turn)]
    beyond = [found[min(outer, key=abs)]] if outer else far[sense]
    starts = [found[turn]] if turn in found else []
    for rows in beyond:
        starts.append(on_turn(lambda share, far=rows: blended(found[inner], far, share), SHARES, turn, bound_rad))
    return [rows for rows in starts if rows is not None]


def steering(workers: int) -> dict:
    """The steering family at the follower's period and amplitude bound: per turn, the fastest Fourier gait
    and the fastest offset square (the baseline) that turn so much per cycle. The straight gait is searched
    first, then the turns outwards, each search starting from :func:`start_gaits` as well; then the turns inwards
    again from :func:`between_gaits`, keeping the faster of each turn's two gaits."""
    bound = config.load().follow.amplitude_rad
    far, found, gaits = extremes(), {}, {}
    for turn in sorted(TURNS_RAD, key=lambda t: (abs(t), t)):
        gaits[turn] = steering_search(turn, start_gaits(turn, found, far, bound), workers)
        if gaits[turn]["feasible"]:
            found[turn] = np.array(gaits[turn]["fourier"])
    for turn in sorted((t for t in TURNS_RAD if t != 0.0), key=lambda t: (-abs(t), t)):
        again = steering_search(turn, between_gaits(turn, found, far, bound), workers)
        first = gaits[turn]
        if again["feasible"] and (not first["feasible"] or again["twin"]["speed_mps"] > first["twin"]["speed_mps"]):
            gaits[turn], found[turn] = again, np.array(again["fourier"])
    ordered = [gaits[turn] for turn in TURNS_RAD]
    return {"period_s": config.load().follow.period_s, "amplitude_max_rad": bound, "gaits": ordered}


def turns(workers: int) -> dict:
    """Steering's rotations on the spot: per sense, the Fourier loop that turns the most per cycle at steering's
    period (follow.steer_period_s) within the follower's amplitude bound while it swims at most TURN_SPEED_CAP_MPS,
    searched without the square's seeds (no square turns as much on the spot)."""
    f = config.load().follow
    found = {}
    for side in ("left", "right"):
        top = {"plant": "twin", "objective": f"turn_{side}", "family": "fourier", "harmonics": HARMONICS}
        top |= {"max_evaluations": TURN_BUDGET, "seed": 0}
        limits = {"amplitude_max_rad": f.amplitude_rad, "speed_max_mps": TURN_SPEED_CAP_MPS}
        s = _optimise(spec_text(top, {"fixed": {"gait.period_s": f.steer_period_s}, "limits": limits}), workers, False)
        optimum = s["optimum"]
        found[side] = {"feasible": optimum["feasible"], "fourier": optimum["overrides"]["gait.fourier"]}
        found[side] |= s["twin"] or {}  # none where the search was stopped before its check
        print(f"turns: {side}: {found[side]}", flush=True)
    setting = {"period_s": f.steer_period_s, "amplitude_max_rad": f.amplitude_rad, "speed_max_mps": TURN_SPEED_CAP_MPS}
    return setting | {"turns": found}


def turns_toml(result: dict) -> str:
    """Steering's rotations as a parameter file (follow.turn_left_fourier and turn_right_fourier, the defaults),
    with what the twin measured of each loop run alone."""
    head = "# Steering's rotations on the spot, made by scripts/gait_design.py turns: per sense, the loop that turns\n"
    head += f"# the most per cycle at {result['period_s']:g} s within {result['amplitude_max_rad']:g} rad, swimming "
    head += f"at most {100 * result['speed_max_mps']:g} cm/s.\n"
    for side, t in result["turns"].items():
        if "speed_mps" not in t:  # the search was stopped before its check on the twin
            head += f"# {side}: not checked on the twin\n"
            continue
        head += f"# {side}: {t['net_rotation_per_cycle_rad']:+.4f} rad per cycle at {100 * t['speed_mps']:.3f} cm/s\n"
    rows = {f"turn_{side}_fourier": t["fourier"] for side, t in result["turns"].items()}
    return head + tomli_w.dumps({"follow": rows})


def write_turns(result: dict, folder: outputs.RunFolder) -> None:
    folder.write_json("turns.json", result)
    folder.write_text("turns.toml", turns_toml(result))


def family_toml(result: dict) -> str:
    """The steering family as a parameter file: one [[gait]] per turn, with what the twin measured."""
    head = (
        "# The follower's steering family, made by scripts/gait_design.py steering: per turn per cycle, the fastest\n"
        f"# {HARMONICS}-harmonic Fourier gait at follow.period_s within follow.amplitude_rad (gait.kind =\n"
        "# fourier with this gait.fourier and gait.period_s selects one), its speed and turn measured on the twin\n"
        "# at its default physics step, as the follower runs it.\n"
    )
    gaits = [
        {
            "turn_per_cycle_rad": g["turn_per_cycle_rad"],
            "period_s": g["period_s"],
            "cycles": g["cycles"],
            "fourier": g["fourier"],
            "speed_mps": g["twin_default_step"]["speed_mps"],
            "net_rotation_per_cycle_rad": g["twin_default_step"]["net_rotation_per_cycle_rad"],
        }
        for g in result["gaits"]
        if g["feasible"]
    ]
    missing = [f"{g['turn_per_cycle_rad']:+g}" for g in result["gaits"] if not g["feasible"]]
    if missing:
        head += f"# No gait of the family was found turning {', '.join(missing)} rad per cycle.\n"
    return head + tomli_w.dumps({"gait": gaits})


def folder_for(path: Path, part: str) -> outputs.RunFolder:
    """The part's output folder, checked before its searches start: new, or holding only what an earlier run of
    this script wrote (as its manifest lists it), which is replaced."""
    return outputs.prepare(path.relative_to(ROOT), True, ["scripts/gait_design.py", part])


def write_steering(result: dict, folder: outputs.RunFolder) -> None:
    folder.write_json("family.json", result)
    folder.write_text("family.toml", family_toml(result))
    points = {
        "fourier (optimised)": [
            (g["twin"]["net_rotation_per_cycle_rad"], g["twin"]["speed_mps"]) for g in result["gaits"] if g["feasible"]
        ],
        "offset square": [
            (g["offset_square"]["net_rotation_per_cycle_rad"], g["offset_square"]["speed_mps"])
            for g in result["gaits"]
            if g["offset_square"]["feasible"] and g["offset_square"]["speed_mps"] is not None
        ],
    }
    path = folder.file("speed_against_turn.png")
    folder.record(figures.points(points, "net rotation per cycle (rad)", "speed (m/s)", path))


def write_periods(result: dict, folder: outputs.RunFolder) -> None:
    folder.write_json("periods.json", result)
    points = {
        label: [(r["period_s"], r[name]["speed_mps"]) for r in result["rows"] if r[name]["feasible"]]
        for label, name in (("fourier (optimised)", "optimum"), ("square", "baseline"))
    }
    path = folder.file("speed_against_period.png")
    folder.record(figures.points(points, "period (s)", "speed (m/s)", path))


def write_front(result: dict, folder: outputs.RunFolder) -> None:
    folder.write_json("front.json", result)
    points = {
        fam: [
            (r["speed_mps"], r["cost_of_transport"])
            for r in result["rows"]
            if r["family"] == fam and r.get("speed_mps")
        ]
        for fam in ("fourier", "square", "circle")
    }
    path = folder.file("front.png")
    folder.record(figures.points(points, "speed (m/s)", "cost of transport (electrical)", path))


def _num(value, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}g}"


def steering_table() -> str:
    result = json.loads((STEERING / "family.json").read_text())
    straight = next(g for g in result["gaits"] if g["turn_per_cycle_rad"] == 0.0)["twin"]["speed_mps"]
    lines = [
        "| turn asked (rad/cycle) | optimised: turn | speed (cm/s) | of the straight | offset square: turn | "
        "speed (cm/s) | optimised / square |",
        "|---|---|---|---|---|---|---|",
    ]
    for g in result["gaits"]:
        t, s = g["twin"], g["offset_square"]
        square = s["feasible"] and s["speed_mps"] is not None
        ratio = t["speed_mps"] / s["speed_mps"] if g["feasible"] and square else None
        found = (
            f"{t['net_rotation_per_cycle_rad']:+.3f} | {100 * t['speed_mps']:.2f} | {t['speed_mps'] / straight:.0%}"
            if g["feasible"]
            else "none found | - | -"
        )
        shown = f"{s['net_rotation_per_cycle_rad']:+.3f} | {100 * s['speed_mps']:.2f}" if square else "none found | -"
        lines.append(f"| {g['turn_per_cycle_rad']:+.2f} | {found} | {shown} | {_num(ratio)} |")
    return "\n".join(lines)


def optimum_table() -> str:
    lines = [
        "| SPEC | searched on | objective | optimum on the twin: speed (cm/s) | cost of transport | turn (rad/cycle) "
        "| period (s) | predicted speed (cm/s) | best square: speed (cm/s) | cost of transport | turn (rad/cycle) "
        "| half-side (rad) | period (s) | ratio | 5x finer step: largest change |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name in COMMANDS:
        path = OPTIMISE / name / "optimisation.json"
        if not path.is_file():
            lines.append(f"| `examples/optimise/{name}.toml` | not run yet |" + " |" * 13)
            continue
        s = json.loads(path.read_text())
        t, b = s["twin"], s["baseline"]
        key = objective_figure(s["objective"])
        changes = [largest_change(check) for check in s["checks"].values()]
        lines.append(
            f"| `examples/optimise/{name}.toml` | {s['plant']} | {s['objective']} | {100 * t['speed_mps']:.2f} | "
            f"{_num(t['cost_of_transport'])} | {t['net_rotation_per_cycle_rad']:+.3f} | "
            f"{s['optimum']['period_s']:.3g} | "
            f"{100 * s['optimum']['figures']['speed_mps']:.2f} | {100 * b['speed_mps']:.2f} | "
            f"{_num(b['cost_of_transport'])} | {b['net_rotation_per_cycle_rad']:+.3f} | {b['amplitude_rad']:.3g} | "
            f"{b['period_s']:.3g} | "
            f"{t[key] / b[key]:.2f}x | {max(c for c in changes if c is not None):.2%} |"
        )
    return "\n".join(lines)


def periods_table() -> str:
    path = OPTIMISE / "periods" / "periods.json"
    if not path.is_file():
        return "Not measured yet: `python scripts/gait_design.py periods` measures it."
    lines = [
        "| period (s) | fastest straight loop (cm/s) | time at the supply voltage, rear / front | range of motion "
        "made, of the asked | best square (cm/s) | time at the supply voltage | range of motion made | loop / square |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in json.loads(path.read_text())["rows"]:
        cells = []
        for name in ("optimum", "baseline"):
            g = r[name]
            cells += [f"{100 * g['speed_mps']:.2f}" if g["feasible"] else "none", _fractions(g["saturated_fraction"])]
            cells.append(_fractions(g["swept_share"]))
        found = r["optimum"]["feasible"] and r["baseline"]["feasible"]
        ratio = f"{r['optimum']['speed_mps'] / r['baseline']['speed_mps']:.2f}x" if found else "-"
        lines.append(f"| {r['period_s']:g} | " + " | ".join(cells) + f" | {ratio} |")
    fastest = OPTIMISE / "fastest" / "optimisation.json"
    if fastest.is_file():  # the period searched too: each family at its own fastest period
        f = json.loads(fastest.read_text())
        loop, square = f["optimum"], f["baseline"]
        checks = f["checks"]
        cells = [
            f"{100 * f['twin']['speed_mps']:.2f} at {loop['period_s']:.3g} s",
            _fractions(checks["optimum"]["saturated_fraction"]),
            _fractions(checks["optimum"].get("swept_share")),
            f"{100 * square['speed_mps']:.2f} at {square['period_s']:.3g} s",
            _fractions(checks["baseline"]["saturated_fraction"]),
            _fractions(checks["baseline"].get("swept_share")),
        ]
        ratio = f["twin"]["speed_mps"] / square["speed_mps"]
        lines.append("| free (`fastest.toml`) | " + " | ".join(cells) + f" | {ratio:.2f}x |")
        lines += ["", _periods_verdict(json.loads(path.read_text())["rows"], f)]
    return "\n".join(lines)


def _periods_verdict(rows: list[dict], fastest: dict) -> str:
    """The loop's advantage over the square at the longest fixed period and at each family's fastest, with the
    largest share of the time a motor spends at its supply voltage and the joints' range of motion made (the
    least and the most share of the asked) under each."""
    both = [r for r in rows if r["optimum"]["feasible"] and r["baseline"]["feasible"]]
    if not both:
        return "No fixed period has both a loop and a square within the limits."
    slow = max(both, key=lambda r: r["period_s"])
    runs = {
        "slow": (slow["optimum"], slow["baseline"]),
        "fast": (fastest["checks"]["optimum"], fastest["checks"]["baseline"]),
    }
    saturation = {k: max(run["saturated_fraction"][j] for run in pair for j in (0, 1)) for k, pair in runs.items()}
    swept = {
        k: [v for run in pair for v in (run.get("swept_share") or []) if v is not None] for k, pair in runs.items()
    }
    ratio = {
        "slow": slow["optimum"]["speed_mps"] / slow["baseline"]["speed_mps"],
        "fast": fastest["twin"]["speed_mps"] / fastest["baseline"]["speed_mps"],
    }
    made = {
        k: f", the joints making {min(v):.0%}-{max(v):.0%} of the range asked" if v else "" for k, v in swept.items()
    }
    return (
        f"At {slow['period_s']:g} s the loop goes {ratio['slow']:.2f}x the square, a motor at its supply voltage at "
        f"most {saturation['slow']:.0%} of the time{made['slow']}; at each family's fastest period "
        f"{ratio['fast']:.2f}x, a motor at its supply voltage up to {saturation['fast']:.0%} of the time{made['fast']}."
    )


def _fractions(values: list | None) -> str:
    """Rear / front shares as percentages."""
    return "-" if values is None else " / ".join("-" if v is None else f"{v:.0%}" for v in values)


def front_table() -> str:
    path = OPTIMISE / "front" / "front.json"
    if not path.is_file():
        return "Not measured yet: `python scripts/gait_design.py front` measures it."
    rows = json.loads(path.read_text())["rows"]
    lines = [
        "| speed at least (cm/s) | fourier: CoT | speed | square: CoT | speed | circle: CoT | speed "
        "| 5x finer step: largest change |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for speed in dict.fromkeys(r["speed_min_mps"] for r in rows):
        cells, changes = [], []
        for fam in ("fourier", "square", "circle"):
            r = next((r for r in rows if r["speed_min_mps"] == speed and r["family"] == fam), {})
            feasible = r.get("speed_mps") is not None and r["speed_mps"] >= speed * 0.999
            cells += [_num(r.get("cost_of_transport")), f"{100 * r['speed_mps']:.2f}"] if feasible else ["none", "-"]
            changes += [r["finer_step_change"]] if feasible and r.get("finer_step_change") is not None else []
        largest = f"{max(changes):.2%}" if changes else "-"
        lines.append(f"| {100 * speed:.1f} | " + " | ".join(cells) + f" | {largest} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("parts", nargs="*", metavar="PART", help=f"of {', '.join(PARTS)} (default: all)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--tables-only", action="store_true", help="only rewrite the README's tables")
    add_write_option(parser)
    args = parser.parse_args()
    os.chdir(ROOT)
    unknown = sorted(set(args.parts) - set(PARTS))
    if unknown:
        parser.error(f"no part {unknown[0]!r} (of {', '.join(PARTS)})")
    if not args.tables_only:
        for part in args.parts or PARTS:
            if part in COMMANDS:
                if part == "efficient":
                    write_efficient_spec()
                run_command(part, args.workers)
            elif part == "periods":
                folder = folder_for(OPTIMISE / "periods", part)
                write_periods(periods(args.workers), folder)
            elif part == "turns":
                folder = folder_for(TURNS, part)
                write_turns(turns(args.workers), folder)
            elif part == "front":
                folder = folder_for(OPTIMISE / "front", part)
                write_front(front(args.workers), folder)
            else:
                folder = folder_for(STEERING, part)
                write_steering(steering(args.workers), folder)
    if args.write is not None:
        replace_block(args.write, "optimise", optimum_table())
        replace_block(args.write, "periods", periods_table())
        replace_block(args.write, "front", front_table())
        replace_block(args.write, "steering", steering_table())
    else:
        print(optimum_table(), periods_table(), front_table(), steering_table(), sep="\n\n")


if __name__ == "__main__":
    main()
