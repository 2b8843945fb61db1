"""An optimisation's outputs: optimum.toml (the overrides that select the optimum, for any command's
--params), optimisation.json, history.csv (every evaluation), report.md (every verdict computed from the
figures) and its figures, with a copy of the SPEC so that the folder holds all it takes to rerun it."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import tomli_w

from controllers.gaits import gait_from_params
from purcell_twin.optimise.search import FIGURES, MINIMISED, misses, objective_figure
from purcell_twin.optimise.spec import OptimiseSpec
from purcell_twin.optimise.study import FINER_STEP, STEP_TOLERANCE, TWIN_TOLERANCE, relative_changes
from purcell_twin.output import figures, outputs
from purcell_twin.runs import commands
from purcell_twin.settings import config

OPTIMUM, SUMMARY, HISTORY, REPORT, SPEC = "optimum.toml", "optimisation.json", "history.csv", "report.md", "spec.toml"
UNITS = {
    "speed_mps": ("speed", "m/s"),
    "cost_of_transport": ("cost of transport", "-"),
    "mechanical_cost_of_transport": ("mechanical cost of transport", "-"),
    "distance_per_cycle_m": ("distance per cycle", "m"),
    "net_rotation_per_cycle_rad": ("rotation per cycle", "rad"),
}


def optimum_text(spec: OptimiseSpec, summary: dict) -> str:
    """The optimum as a parameter file: the SPEC's fixed overrides and the gait (with the cycles its evaluation
    ran), on the twin."""
    point = summary["optimum"]
    table = config.nest({**point["overrides"], "gait.plant": "twin"})
    head = [
        f"# The optimum of `purcell-twin optimise {Path(spec.file).name}` (status {summary['status']}, objective "
        f"{spec.objective}, family {spec.family}); preset {spec.preset}. Use with --params FILE.",
    ]
    return "\n".join(head) + "\n" + tomli_w.dumps(table)


def history_csv(history: list[dict]) -> str:
    """Every evaluation: its search, number, penalised objective, whether it met the limits, its figures."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["search", "evaluation", "status", "feasible", "penalised", "period_s", *FIGURES, "gait"])
    for e in history:
        f = e["figures"] or {}
        gait = json.dumps(e["coordinates"], separators=(",", ":"))  # the family's coordinates (rad), after repair
        writer.writerow(
            [e["search"], e["evaluation"], e["status"], e["feasible"], repr(e["penalised"]), repr(e["period_s"])]
            + ["" if f.get(k) is None else repr(f[k]) for k in FIGURES]
            + [gait]
        )
    return out.getvalue()


def _num(value, digits: int = 4) -> str:
    return "-" if value is None else f"{value:.{digits}g}"


def verdicts(spec: OptimiseSpec, summary: dict) -> list[str]:
    """Conclusions computed from the figures: what a stopped search did not check, the limits as the twin
    measures both gaits, the optimum against the best square, the finer step, and (for an analytic search)
    the twin against the prediction."""
    lines = []
    twin, base = summary["twin"], summary["baseline"]
    if summary["status"] != "completed":
        unchecked = "the optimum was not found yet" if summary["optimum"] is None else "the best point reached"
        lines.append(
            f"- **Stopped** ({summary['status']}): {unchecked}; the figures are the search's own, not re-run on the "
            "twin nor at the finer step."
        )
    for name, measured in (("optimum", twin), ("baseline", base)):
        if measured is None or measured.get("speed_mps") is None:
            continue
        missed = misses(spec, measured)
        if missed:
            limits = summary["limits"]
            said = []
            if "speed" in missed:
                said.append(f"speed {_num(measured['speed_mps'])} m/s below the floor {limits['speed_min_mps']:g}")
            if "speed_cap" in missed:
                said.append(f"speed {_num(measured['speed_mps'])} m/s above the cap {limits['speed_max_mps']:g}")
            if "turn" in missed:
                said.append(
                    f"turn {measured['net_rotation_per_cycle_rad']:+.4f} rad per cycle outside "
                    f"{limits['net_rotation_per_cycle_rad']:g} +- {limits['rotation_tolerance_rad']:g}"
                )
            lines.append(f"- **The {name} misses the limits on the twin**: {'; '.join(said)}.")
    key = objective_figure(summary["objective"])
    if twin is not None and base is not None and base.get(key) and twin.get(key) is not None:
        ratio = twin[key] / base[key]
        what = "lower" if summary["objective"] in MINIMISED else "higher"
        lines.append(
            f"- On the twin the optimum's {UNITS[key][0]} is {_num(twin[key])} {UNITS[key][1]}, {ratio:.3f}x the "
            f"best square's ({_num(base[key])}; {what} is better)."
        )
    for name, check in summary["checks"].items():
        if check is None or check["finer_timestep"]["relative_change"] is None:
            continue
        changes = {k: v for k, v in check["finer_timestep"]["relative_change"].items() if v is not None}
        worst = max(changes, key=lambda k: abs(changes[k]))
        met = all(abs(v) <= STEP_TOLERANCE for v in changes.values())
        lines.append(
            f"- The {name}'s figures at a {FINER_STEP}x finer physics step "
            f"({check['finer_timestep']['timestep_s']:g} s) "
            f"{'hold' if met else 'do not hold'} within {STEP_TOLERANCE:.0%}: the largest change is "
            f"{changes[worst]:+.2%} ({UNITS[worst][0]})."
        )
    if summary["plant"] == "analytic" and summary["optimum"] is not None and twin is not None:
        changes = relative_changes(summary["optimum"]["figures"], twin) or {}
        speed = changes.get("speed_mps")
        check = summary["checks"]["optimum"] or {}
        if speed is not None:
            line = (
                f"- The twin's speed of the optimum found on the analytic model is {speed:+.1%} from the analytic "
                f"prediction ({'within' if abs(speed) <= TWIN_TOLERANCE else 'beyond'} {TWIN_TOLERANCE:.0%})"
            )
            tracking, saturated = check.get("tracking_rms_rad"), check.get("saturated_fraction")
            if abs(speed) > TWIN_TOLERANCE and tracking is not None and saturated is not None:
                line += (
                    ": the analytic model's joints follow the gait exactly, the twin's through the motors and the "
                    f"PD, with RMS errors of {tracking[0]:.3f} and {tracking[1]:.3f} rad (rear, front) and the "
                    f"motors at their supply voltage {saturated[0]:.0%} and {saturated[1]:.0%} of the time"
                )
            lines.append(line + ".")
    if summary["optimum"] is not None and not summary["optimum"]["feasible"]:
        lines.append("- **No gait met the limits**: the optimum reported is the one nearest to them.")
    return lines


def markdown(spec: OptimiseSpec, summary: dict) -> str:
    limits = summary["limits"]
    turn = limits["net_rotation_per_cycle_rad"]
    md = [
        f"# Optimisation: {Path(spec.file).name}",
        "",
        f"Status **{summary['status']}** ({summary['message']}). Objective {summary['objective']} over the "
        f"{summary['family']} family"
        + (f" ({summary['harmonics']} harmonics)" if summary["harmonics"] else "")
        + f", searched on the {summary['plant']}"
        + (f", {len(summary['starts'])} start gait(s) of the SPEC in its first generation" if summary["starts"] else "")
        + f"; {summary['evaluations']} evaluations in "
        f"{summary['wall_time_s']:.1f} s on {summary['workers']} worker(s). Limits: speed at least "
        f"{limits['speed_min_mps']:g} m/s"
        + ("" if limits["speed_max_mps"] is None else f" and at most {limits['speed_max_mps']:g} m/s")
        + ", "
        + (
            "any turn per cycle"
            if turn is None
            else f"a turn of {turn:g} +- {limits['rotation_tolerance_rad']:g} rad per cycle"
        )
        + f", |alpha| at most {limits['amplitude_max_rad']:.4g} rad.",
        "",
        *verdicts(spec, summary),
        "",
        "## Figures on the twin",
        "",
        "| gait | period (s) | "
        + " | ".join(f"{UNITS[k][0]} ({UNITS[k][1]})" for k in FIGURES)
        + " | time at the supply voltage, rear / front |",
        "|---|---|" + "---|" * len(FIGURES) + "---|",
    ]
    for name in ("optimum", "baseline"):
        check = summary["checks"].get(name)
        point = summary[name]
        if point is None:
            continue
        f = (check or {}).get("figures") or {}
        saturated = (check or {}).get("saturated_fraction")
        shown = "-" if saturated is None else " / ".join(f"{v:.0%}" for v in saturated)
        md.append(
            f"| {name} | {point['period_s']:.4g} | " + " | ".join(_num(f.get(k)) for k in FIGURES) + f" | {shown} |"
        )
    if summary["starts"]:
        md += ["", "## Start gaits", "", *_start_rows(summary["starts"])]
    optimum = summary["optimum"]
    if optimum is not None:
        md += ["", "## The optimum", "", "| coordinate | value (rad) |", "|---|---|"]
        md += [f"| {k} | {v:.5g} |" for k, v in optimum["coordinates"].items()]
    md += [
        "",
        "![](figures/loops.png)",
        "",
        "![](figures/trajectories.png)",
        "",
        "![](figures/history.png)",
        "",
    ]
    return "\n".join(md)


def _start_rows(starts: list[dict]) -> list[str]:
    """The [[start]] gaits as the search evaluated them, a table."""
    rows = [
        "| start | kind | period (s) | status | within the limits | speed (m/s) | rotation per cycle (rad) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in starts:
        if not r["evaluated"]:
            rows.append(f"| {r['start']} | {r['kind']} | {r['period_s']:.4g} | not evaluated (stopped) | - | - | - |")
            continue
        f = r["figures"] or {}
        within = "yes" if r["feasible"] else "no"
        rows.append(
            f"| {r['start']} | {r['kind']} | {r['period_s']:.4g} | {r['status']} | {within} | "
            f"{_num(f.get('speed_mps'))} | {_num(f.get('net_rotation_per_cycle_rad'))} |"
        )
    return rows


def _loop(overrides: dict, preset: str) -> np.ndarray:
    """One period of a gait's joint angles (rad)."""
    params = config.load(preset, dotted=overrides)
    gait = gait_from_params(params)
    return gait(np.linspace(0.0, gait.period_s, 400))[0]


def write_report(spec: OptimiseSpec, result: dict, folder: outputs.RunFolder) -> Path:
    """Every output of an optimisation; the report's path."""
    summary = result["summary"]
    folder.write_text(SPEC, f"# {spec.file} as used by purcell-twin optimise.\n" + spec.source)
    folder.write_json(SUMMARY, summary)
    folder.write_text(HISTORY, history_csv(result["history"]))
    points = {name: summary[name] for name in ("optimum", "baseline") if summary[name] is not None}
    if summary["optimum"] is not None:
        folder.write_text(OPTIMUM, optimum_text(spec, summary))
    if points:
        loops = {name: _loop(p["overrides"], spec.preset) for name, p in points.items()}
        folder.record(figures.shape_loops(loops, spec.bound_rad, folder.file("figures/loops.png")))
        poses = {}
        for name, p in points.items():
            params = config.load(spec.preset, dotted={**p["overrides"], "gait.plant": "twin"})
            poses[name] = commands.run("gait", params)[1].pose
        folder.record(figures.trajectories(poses, folder.file("figures/trajectories.png"), "on the twin"))
    label = {
        "speed": "speed, negated (m/s)",
        "distance_per_cycle": "distance per cycle, negated (m)",
        "turn_left": "turn per cycle, negated (rad)",
        "turn_right": "turn per cycle (rad)",
    }.get(spec.objective, "cost of transport (-)")
    history_png = folder.file("figures/history.png")
    folder.record(figures.optimisation_history(result["history"], f"{label}, within the limits", history_png))
    return folder.write_text(REPORT, markdown(spec, summary))


def describe(summary: dict, report: Path) -> str:
    """The result line of an optimisation."""
    twin, base = summary["twin"] or {}, summary["baseline"] or {}
    speed = _num(twin.get("speed_mps"))
    return (
        f"optimisation {summary['status']}: {summary['objective']} {_num(summary['value'])} on the "
        f"{summary['plant']} after {summary['evaluations']} evaluations; twin speed {speed} m/s, cost of transport "
        f"{_num(twin.get('cost_of_transport'))} (best square {_num(base.get('speed_mps'))} m/s, "
        f"{_num(base.get('cost_of_transport'))}); report {report}"
    )
