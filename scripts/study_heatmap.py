"""The example study's heat map and reading: mean follower MSE over the mocap seeds against the threshold
(rows) and the current (columns), one panel per front-motor constant, from a sweep of
examples/follower_study.toml. Writes DIR/heatmap.png; prints the reading, or with ``--write README.md``
puts it between the README's markers."""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  after choosing the headless backend
import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402
from readme_block import add_write_option, replace_block  # noqa: E402

THRESHOLD, CX, CY, MOTOR = (
    "param.follow.threshold_m",
    "param.fluid.current_x_mps",
    "param.fluid.current_y_mps",
    "param.motor.front_motorconst_scale",
)


def mean_mse(rows: list[dict]) -> dict:
    """Mean MSE (cm²) over the seeds of every (threshold, current x, current y, motor) point that completed."""
    groups: dict = {}
    for row in rows:
        if row["status"] == "completed" and row["mse_m2"] is not None:
            groups.setdefault((row[THRESHOLD], row[CX], row[CY], row[MOTOR]), []).append(row["mse_m2"] * 1e4)
    return {key: float(np.mean(values)) for key, values in groups.items()}


def heatmap(mse: dict, path: Path) -> None:
    thresholds, motors = sorted({k[0] for k in mse}), sorted({k[3] for k in mse})
    currents = sorted({(k[1], k[2]) for k in mse})
    fig, axes = plt.subplots(1, len(motors), figsize=(4.2 * len(motors), 3.6), sharey=True, squeeze=False)
    top = max(mse.values())
    for ax, motor in zip(axes[0], motors):
        grid = np.array([[mse.get((t, cx, cy, motor), np.nan) for cx, cy in currents] for t in thresholds])
        image = ax.imshow(grid, cmap="viridis", vmin=0, vmax=top, aspect="auto")
        ax.set_xticks(range(len(currents)), [f"{cx * 100:+.0f},{cy * 100:+.0f}" for cx, cy in currents], rotation=60)
        ax.set_yticks(range(len(thresholds)), [f"{t:.2f}" for t in thresholds])
        ax.set_xlabel("current x, y (cm/s)")
        ax.set_title(f"front motor constant x{motor:g}")
    axes[0][0].set_ylabel("threshold e_th (m)")
    fig.colorbar(image, ax=axes[0].tolist(), label="mean MSE over seeds (cm²)")
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def reading(mse: dict, runs: int, failed: int) -> list[str]:
    """What the table says, counted from it."""
    thresholds = sorted({k[0] for k in mse})
    cells = sorted({k[1:] for k in mse})
    rising = sum(all(mse[(a, *c)] <= mse[(b, *c)] for a, b in zip(thresholds, thresholds[1:])) for c in cells)
    by_current: dict = {}
    for (_, cx, cy, _), value in mse.items():
        by_current.setdefault((cx, cy), []).append(value)
    worst = max(by_current, key=lambda c: np.mean(by_current[c]))
    still = np.mean(by_current[(0.0, 0.0)])
    motors = sorted({k[3] for k in mse})
    spread = [abs(mse[(t, cx, cy, m)] / mse[(t, cx, cy, 1.0)] - 1) for t, cx, cy, m in mse if m != 1.0]
    return [
        f"- {runs} runs, {failed} failed. The MSE grows with the threshold at every step in {rising} of "
        f"{len(cells)} (current, motor) cells.",
        f"- The current that costs most, averaged over thresholds and motors: ({worst[0] * 100:+.0f}, "
        f"{worst[1] * 100:+.0f}) cm/s, mean MSE {np.mean(by_current[worst]):.0f} cm² against {still:.0f} cm² "
        "in still water.",
        f"- A front-motor constant of x{motors[0]:g} or x{motors[-1]:g} instead of x1 changes the MSE by "
        f"{np.median(spread) * 100:.0f} % in the median point, by up to {max(spread) * 100:.0f} %.",
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("folder", type=Path, help="the sweep's --out folder")
    add_write_option(parser)
    args = parser.parse_args()
    rows = pq.read_table(args.folder / "sweep.parquet").to_pylist()
    mse = mean_mse(rows)
    heatmap(mse, args.folder / "heatmap.png")
    block = "\n".join(reading(mse, len(rows), sum(r["status"] != "completed" for r in rows)))
    print(block)
    if args.write:
        replace_block(args.write, "study", block)


if __name__ == "__main__":
    main()
