"""Throughput benchmark: each plant against a baseline measured in the same run; prints a Markdown table."""

from __future__ import annotations

import argparse
import time

from controllers.gaits import gait_from_params
from twin import config
from twin.analytic import AnalyticModel


def best_of(fn, repeats: int) -> float:
    """Smallest wall time of ``repeats`` calls, s (the least disturbed by the shared machine)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def analytic_rows(repeats: int) -> list[tuple[str, float, float]]:
    """(name, simulated s, wall s) of the analytic model, 10 cycles of the default 4 s square gait."""
    params = config.load(dotted={"gait.cycles": 10})
    gait = gait_from_params(params)
    rows = []
    for regime in ("inertial", "stokes"):
        model = AnalyticModel(config.apply(params, dotted={"sim.regime": regime}))
        model.simulate(gait, 1)  # compile and warm up
        wall = best_of(lambda: model.simulate(gait, 10), repeats)
        rows.append((f"analytic {regime}, 10 x 4 s square", 10 * gait.period_s, wall))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print("| run | simulated (s) | wall (s) | x real time |")
    print("|---|---|---|---|")
    for name, sim, wall in analytic_rows(args.repeats):
        print(f"| {name} | {sim:.0f} | {wall:.3f} | {sim / wall:.0f} |")


if __name__ == "__main__":
    main()
