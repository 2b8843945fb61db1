"""The README's path-following table: every path, case 1, case 2 and open loop, on the twin (seed 0)."""

from __future__ import annotations

import argparse

from purcell_twin.follow_run import run_follow
from twin import config

MODES = {
    "case 1 (0.10 m)": {"follow.threshold_m": 0.10},
    "case 2 (0.20 m)": {"follow.threshold_m": 0.20},
    "open loop": {"follow.open_loop": True},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--plant", choices=("twin", "analytic"), default="twin")
    args = parser.parse_args()
    print("| path | mode | reached the end | MSE (cm²) | max abs(e) (cm) | deviation events | rotation primitives |")
    print("|---|---|---|---|---|---|---|")
    for path in ("straight", "inclined", "combined"):
        for mode, dotted in MODES.items():
            params = config.load(dotted={"follow.path": path, "follow.plant": args.plant, **dotted})
            s, _ = run_follow(params)
            deviations = sum(e["kind"] == "deviation" for e in s["events"])
            print(
                f"| {path} | {mode} | {'yes' if s['reached_end'] else 'no'} | {s['mse_m2'] * 1e4:.1f} | "
                f"{s['max_abs_error_m'] * 100:.1f} | {deviations} | {s['n_rotation_primitives']} |"
            )


if __name__ == "__main__":
    main()
