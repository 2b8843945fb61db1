"""The README's path-following tables and their verdicts, computed from runs: every path with case 1, case 2
and open loop on both plants; then the twin in case 1 under a 1 cm/s current from four directions and
under a late, lossy motion capture. ``--write README.md`` replaces the block between the markers."""

from __future__ import annotations

import argparse
import math
from multiprocessing import Pool

from readme_block import add_write_option, publish

from purcell_twin.runs.follow_run import run_follow
from purcell_twin.settings import config

PATHS = ("straight", "inclined", "combined")
PLANTS = ("twin", "analytic")
MODES = {
    "case 1 (0.10 m)": {"follow.threshold_m": 0.10},
    "case 2 (0.20 m)": {"follow.threshold_m": 0.20},
    "open loop": {"follow.open_loop": True},
}
CURRENTS = {f"current toward {deg} deg": math.radians(deg) for deg in (0, 90, 180, 270)}
MOCAP = {
    "mocap 2 s late, 30 % lost": {"mocap.delay_s": 2.0, "mocap.loss": 0.3},
    "mocap 3 s late, 30 % lost": {"mocap.delay_s": 3.0, "mocap.loss": 0.3},
}
HEADER = (
    "| plant | path | run | reached the end (s) | MSE (cm²) | cycle-mean MSE (cm²) | max abs(e) (cm) "
    "| cycle-mean max abs(e) (cm) | in the band | segment / deviation / anticipated events | rotations |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|"
)


def run(job: tuple[str, str, str, dict]) -> tuple[str, str, str, dict]:
    plant, path, label, dotted = job
    summary, _ = run_follow(config.load(dotted={"follow.plant": plant, "follow.path": path, **dotted}))
    return plant, path, label, summary


def row(plant: str, path: str, label: str, s: dict) -> str:
    events = " / ".join(str(s["events_by_kind"][k]) for k in ("segment", "deviation", "anticipated"))
    end = f"yes ({s['time_to_end_s']:.0f})" if s["reached_end"] else f"no ({s['status']})"
    return (
        f"| {plant} | {path} | {label} | {end} | {s['mse_m2'] * 1e4:.1f} | {s['mse_cycle_mean_m2'] * 1e4:.1f} "
        f"| {s['max_abs_error_m'] * 100:.1f} | {s['max_abs_cycle_mean_error_m'] * 100:.1f} "
        f"| {s['in_band_fraction'] * 100:.0f} % | {events} | {s['n_rotation_primitives']} |"
    )


def verdicts(results: dict) -> list[str]:
    """What the tables show, counted from them."""
    pairs = [(plant, path) for plant in PLANTS for path in PATHS]
    one = {k: results[(*k, "case 1 (0.10 m)")] for k in pairs}
    two = {k: results[(*k, "case 2 (0.20 m)")] for k in pairs}
    opened = {k: results[(*k, "open loop")] for k in pairs}
    lower_mse = sum(one[k]["mse_m2"] < two[k]["mse_m2"] for k in pairs)
    same = [f"{plant} {path}" for plant, path in pairs if one[(plant, path)]["mse_m2"] == two[(plant, path)]["mse_m2"]]
    more_rotations = [k for k in pairs if one[k]["n_rotation_primitives"] >= two[k]["n_rotation_primitives"]]
    fewer = ", ".join(f"{plant} {path}" for plant, path in pairs if (plant, path) not in more_rotations)

    def beats_open(case: dict) -> str:
        lost = [
            f"{plant} {path}"
            for plant, path in pairs
            if case[(plant, path)]["mse_m2"] >= opened[(plant, path)]["mse_m2"]
        ]
        return f"{len(pairs) - len(lost)} of {len(pairs)}" + (f" (not: {', '.join(lost)})" if lost else "")

    worst = max(
        s["max_abs_cycle_mean_error_m"] / s["threshold_m"] for key, s in results.items() if key[2].startswith("case")
    )
    return [
        f"- The lower threshold gives the lower MSE in {lower_mse} of {len(pairs)} plant and path pairs"
        + (f" (the same run, no threshold reached: {', '.join(same)})" if same else "")
        + f", and at least as many rotation primitives in {len(more_rotations)}"
        + (f" (not: {fewer})." if fewer else "."),
        f"- Closed loop beats open loop in MSE in {beats_open(one)} pairs in case 1, {beats_open(two)} in case 2.",
        f"- In still water the cycle-mean |e| peaks at {worst:.2f} e_th over both cases, plants and paths.",
    ]


def disturbance_verdicts(results: dict, still: dict) -> list[str]:
    """What the disturbance table shows; ``still`` holds the undisturbed case 1 runs by path."""
    current = [s for key, s in results.items() if key[2] in CURRENTS]
    late = {key: s for key, s in results.items() if key[2] in MOCAP}
    in_band = [s["in_band_fraction"] * 100 for s in current]
    extra = [s["n_rotation_primitives"] - still[key[1]]["n_rotation_primitives"] for key, s in late.items()]
    return [
        f"- With the current the twin reaches the end in {sum(s['reached_end'] for s in current)} of "
        f"{len(current)} runs; the cycle-mean |e| peaks at "
        f"{max(s['max_abs_cycle_mean_error_m'] / s['threshold_m'] for s in current):.2f} e_th, and the cycle mean "
        f"is inside the band {min(in_band):.0f}-{max(in_band):.0f} % of the time.",
        f"- With the late, lossy motion capture it reaches the end in {sum(s['reached_end'] for s in late.values())} "
        f"of {len(late)} runs, with {min(extra):+d} to {max(extra):+d} rotation primitives against the prompt one.",
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_write_option(parser)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    base = [(plant, path, label, dotted) for plant in PLANTS for path in PATHS for label, dotted in MODES.items()]
    disturbed = [
        ("twin", path, label, {"fluid.current_x_mps": 0.01 * math.cos(a), "fluid.current_y_mps": 0.01 * math.sin(a)})
        for path in PATHS
        for label, a in CURRENTS.items()
    ] + [("twin", path, label, dotted) for path in PATHS for label, dotted in MOCAP.items()]
    with Pool(args.workers) as pool:
        done = {(p, path, label): s for p, path, label, s in pool.map(run, base + disturbed)}
    results = {key: done[key[:3]] for key in (job[:3] for job in base)}
    disturbances = {key: done[key[:3]] for key in (job[:3] for job in disturbed)}
    still = {path: done[("twin", path, "case 1 (0.10 m)")] for path in PATHS}
    lines = [HEADER, *(row(*key, s) for key, s in results.items()), "", *verdicts(results), ""]
    lines += [HEADER, *(row(*key, s) for key, s in disturbances.items()), ""]
    lines += disturbance_verdicts(disturbances, still)
    block = "\n".join(lines)
    publish(block, args.write, "follow-tables")


if __name__ == "__main__":
    main()
