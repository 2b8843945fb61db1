"""The README's table of the twin against the analytic model: ``compare`` on the default square gait, 5
cycles, for each hydro model and added-mass form, in replay and reference mode. ``--write README.md``
replaces the block between the markers."""

from __future__ import annotations

import argparse

from readme_block import add_write_option, publish

from purcell_twin.runs.compare import compare
from purcell_twin.settings import config

# (twin hydro model, added-mass form, mode); the analytic model always uses the form given
ROWS = (
    ("morison", "kirchhoff", "replay"),
    ("morison", "inertial", "replay"),
    ("morison", "kelasidi", "replay"),
    ("morison", "kirchhoff", "reference"),
    ("native_complete", "kirchhoff", "replay"),
    ("native", "kirchhoff", "replay"),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_write_option(parser)
    args = parser.parse_args()
    lines = [
        "| twin | analytic | mode | rel. diff. of displacement per cycle | RMS / max distance |",
        "|---|---|---|---|---|",
    ]
    for model, form, mode in ROWS:
        params = config.load(dotted={"gait.cycles": 5, "hydro.model": model, "hydro.added_mass_form": form})
        summary, _, _ = compare(params, mode)
        twin = f"`{model}`, {form}" if model == "morison" and mode == "replay" else f"`{model}`"
        lines.append(
            f"| {twin} | {form} | {mode} | {100 * summary['rel_diff_displacement']:.2g} % | "
            f"{1e3 * summary['rms_distance_m']:.2g} / {1e3 * summary['max_distance_m']:.2g} mm |"
        )
    step = config.load().sim.timestep_s
    lines += ["", f"(the twin at its default step, {step * 1e3:g} ms)"]
    publish("\n".join(lines), args.write, "compare-table")


if __name__ == "__main__":
    main()
