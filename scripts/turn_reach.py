"""How far a gait can turn per cycle at the follower's period and amplitude bound, measured on the twin: every
rectangle in shape space whose sides lie on a grid of GRID values across the joint range, in both senses, and the
follower's steering family (docs/design.md §7.6) beside it. ``--write README.md`` replaces the block between the
markers; the steering family's ±0.3 rad per cycle (issue 22) is judged against the largest turns found."""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np
from readme_block import add_write_option, publish

from controllers.gaits import PolygonGait, reverse
from controllers.primitives import STEERING_PREFIX
from purcell_twin.runs.characterisation import characterise, library
from purcell_twin.runs.gait_runs import make_plant
from purcell_twin.settings import config

GRID = 8  # values per joint, from -A to A
ASKED_RAD = 0.3  # the steering family's span asked for, rad per cycle
FAMILY = Path(__file__).resolve().parent.parent / "examples" / "steering" / "family.json"  # scripts/gait_design.py


def offset_square_reach() -> list[float]:
    """The turns per cycle (rad) of the best offset squares ``optimise`` found where ±ASKED_RAD was asked, from the
    shipped steering family's results (none found there within its tolerance)."""
    gaits = json.loads(FAMILY.read_text())["gaits"]
    asked = [g for g in gaits if abs(g["turn_per_cycle_rad"]) == ASKED_RAD]
    return [g["offset_square"]["net_rotation_per_cycle_rad"] for g in asked]


def rectangles(amplitude_rad: float) -> list[tuple[tuple[float, float, float, float], str, np.ndarray]]:
    """Every grid rectangle (rear low, rear high, front low, front high), in both senses, with its corners."""
    values = np.linspace(-amplitude_rad, amplitude_rad, GRID)
    out = []
    for (x0, x1), (y0, y1) in itertools.product(itertools.combinations(values, 2), repeat=2):
        corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
        out += [((x0, x1, y0, y1), "ccw", corners), ((x0, x1, y0, y1), "cw", reverse(corners))]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_write_option(parser)
    args = parser.parse_args()
    params = config.load()
    a, period = params.follow.amplitude_rad, params.follow.period_s
    plant = make_plant(params, "twin")
    found = []
    for bounds, sense, corners in rectangles(a):
        _, profile = characterise(plant, PolygonGait(corners, period))
        dx, dy, turn = profile[-1]
        found.append((float(turn), float(np.hypot(dx, dy)) / period, bounds, sense))
    found.sort()
    family = library(plant, a, period, "steer")
    turns = [float(p.net[2]) for name, p in family.items() if name.startswith(STEERING_PREFIX)]
    straight = float(np.linalg.norm(family["translate"].net[:2]))
    near = [
        float(np.linalg.norm(p.net[:2])) / straight
        for name, p in family.items()
        if name.startswith(STEERING_PREFIX) and abs(float(p.net[2] - family["translate"].net[2])) <= 0.1
    ]
    lines = [
        "| rectangle (rad) | sense | turn (rad/cycle) | speed (cm/s) |",
        "|---|---|---|---|",
    ]
    for turn, speed, (x0, x1, y0, y1), sense in (found[0], found[-1]):
        box = f"α1 ∈ [{x0:+.2f}, {x1:+.2f}], α2 ∈ [{y0:+.2f}, {y1:+.2f}]"
        lines.append(f"| {box} | {sense} | {turn:+.3f} | {speed * 100:.2f} |")
    lowest, highest = found[0][0], found[-1][0]
    squares = offset_square_reach()
    reach = min(max(-lowest, *(-t for t in squares)), max(highest, *squares))  # the nearer side, its best gait
    short = max(0.0, 1 - reach / ASKED_RAD)
    lines += [
        "",
        f"- Of {len(found)} rectangles at T = {period:g} s within ±{a:g} rad (a grid of {GRID} values a joint), the "
        f"largest turns are {lowest:+.3f} and {highest:+.3f} rad per cycle; the offset squares `optimise` found where "
        f"±{ASKED_RAD:g} was asked turn {', '.join(f'{t:+.3f}' for t in squares)}. No gait measured reaches "
        f"±{ASKED_RAD:g}: the nearer side's best falls {short * 100:.0f} % short.",
        f"- The follower's steering family turns {min(turns):+.3f} to {max(turns):+.3f} rad per cycle; its members "
        f"within 0.1 rad per cycle of the straight gait's turn keep {min(near) * 100:.0f}-{max(near) * 100:.0f} % "
        "of its distance per cycle.",
    ]
    publish("\n".join(lines), args.write, "turn-reach")


if __name__ == "__main__":
    main()
