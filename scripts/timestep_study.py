"""Timestep convergence of the twin: the last of three cycles' displacement (rotation for the bi-square) at
every physics timestep that divides the 200 Hz PD period, against the finest, for every hydro mode, on the
default square gait and on the follower's primitives; with the real-time factor of each run. Prints a
Markdown table and the largest step within the tolerance; ``--write README.md`` replaces its block."""

from __future__ import annotations

import argparse
import math
from multiprocessing import Pool

import numpy as np
from readme_block import add_write_option, publish

from purcell_twin.runs.gait_runs import simulate_gait
from purcell_twin.settings import config

STEPS_S = (0.00025, 0.0005, 0.001, 0.0025, 0.005)  # each divides the PD period, 5 ms
HYDRO = ("native", "native_complete", "morison")
DEFAULTS = config.load()
DEFAULT_HYDRO, DEFAULT_STEP_S = DEFAULTS.hydro.model, DEFAULTS.sim.timestep_s
GAITS = {
    "square, A = pi/4, T = 4 s": {"gait.kind": "square", "gait.amplitude_rad": math.pi / 4, "gait.period_s": 4.0},
    "translation primitive, A = 1.4, T = 2 s": {"gait.kind": "square", "gait.amplitude_rad": 1.4, "gait.period_s": 2.0},
    "bi-square (rotation), A = 1.4, T = 2 s": {
        "gait.kind": "bisquare",
        "gait.amplitude_rad": 1.4,
        "gait.period_s": 2.0,
    },
}
TOLERANCE = 0.005  # the largest relative error of a cycle's motion that a default step may make
CYCLES = 3


def run(job: tuple[str, str, float]) -> tuple[str, str, float, float, float]:
    """(gait, hydro, step, the last cycle's motion, real-time factor)."""
    gait, hydro, step = job
    params = config.load(dotted={**GAITS[gait], "gait.cycles": CYCLES, "hydro.model": hydro, "sim.timestep_s": step})
    traj = simulate_gait(params, "twin")
    last = traj.cycles - 1
    t0, t1 = last * traj.cycle_period_s, traj.cycles * traj.cycle_period_s
    i0, i1 = int(np.argmin(np.abs(traj.t - t0))), int(np.argmin(np.abs(traj.t - t1)))
    if gait.startswith("bi-square"):
        motion = float(traj.pose[i1, 2] - traj.pose[i0, 2])
    else:
        motion = float(np.hypot(*(traj.pose[i1, :2] - traj.pose[i0, :2])))
    return gait, hydro, step, motion, (traj.t[-1] - traj.t[0]) / traj.wall_time_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_write_option(parser)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    jobs = [(gait, hydro, step) for gait in GAITS for hydro in HYDRO for step in STEPS_S]
    with Pool(args.workers) as pool:
        results = {(g, h, s): (m, rtf) for g, h, s, m, rtf in pool.map(run, jobs)}
    finest = min(STEPS_S)
    lines = [
        "| gait | hydro | " + " | ".join(f"{s * 1e3:g} ms" for s in STEPS_S) + " |",
        "|---|---|" + "---|" * len(STEPS_S),
    ]
    within = {hydro: {step: True for step in STEPS_S} for hydro in HYDRO}  # every gait within the tolerance
    for gait in GAITS:
        unit = "rad" if gait.startswith("bi-square") else "m"
        for hydro in HYDRO:
            reference = results[(gait, hydro, finest)][0]
            cells = []
            for step in STEPS_S:
                motion, rtf = results[(gait, hydro, step)]
                error = abs(motion / reference - 1)
                within[hydro][step] &= error <= TOLERANCE
                cells.append(
                    f"{motion:.4f} {unit}, {error * 100:.2f} %, {rtf:.0f}x"
                    if step != finest
                    else f"{motion:.4f} {unit}, {rtf:.0f}x"
                )
            lines.append(f"| {gait} | {hydro} | " + " | ".join(cells) + " |")
    largest = {hydro: max(step for step, ok in steps.items() if ok) for hydro, steps in within.items()}
    per_model = ", ".join(f"{hydro} {step * 1e3:g} ms" for hydro, step in largest.items())
    verdict = (
        "the largest for the default hydro model"
        if DEFAULT_STEP_S == largest[DEFAULT_HYDRO]
        else f"not the default hydro model's largest, {largest[DEFAULT_HYDRO] * 1e3:g} ms"
    )
    finer_needed = [hydro for hydro, step in largest.items() if step < DEFAULT_STEP_S]
    lines += [
        "",
        f"Each cell: the last cycle's motion, its error against {finest * 1e3:g} ms, the real-time factor. The largest "
        f"step that keeps every gait within {TOLERANCE * 100:g} %: {per_model}. `sim.timestep_s` is "
        f"{DEFAULT_STEP_S * 1e3:g} ms, {verdict} ({DEFAULT_HYDRO})"
        + (
            "; " + ", ".join(f"{hydro} needs {largest[hydro] * 1e3:g} ms" for hydro in finer_needed) + "."
            if finer_needed
            else "."
        ),
    ]
    block = "\n".join(lines)
    publish(block, args.write, "timestep-study")


if __name__ == "__main__":
    main()
