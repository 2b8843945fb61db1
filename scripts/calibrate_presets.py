"""Make the presets fitted by ``purcell-twin calibrate``: each TARGETS file in examples/calibration/ fitted
into examples/calibration/NAME/ (its report), its fitted.toml copied to twin/presets/NAME.toml. With
``--write README.md`` the README's summary of the fits, read from their calibration.json, replaces the block
between the markers; ``--summary-only`` rewrites that block from the reports already there."""

from __future__ import annotations

import argparse
import json
import os
import shutil
from pathlib import Path

from readme_block import add_write_option, publish

from purcell_twin import cli
from purcell_twin.calibration.report import WITHIN_SIGMA, held_out_favourite, relative_miss

ROOT = Path(__file__).parents[1]
EXAMPLES = ROOT / "examples" / "calibration"
PRESETS = ROOT / "twin" / "presets"
NAMES = ("paper-sim", "prototype-pool")


def fit(name: str, workers: int | None) -> None:
    """One fit, from the repository's root with relative paths, so that the report and its manifest name no
    folder of this machine; it replaces the previous fit's own files (as its manifest lists them)."""
    os.chdir(ROOT)
    out = EXAMPLES.relative_to(ROOT) / name
    argv = ["calibrate", str(EXAMPLES.relative_to(ROOT) / f"{name}.toml"), "--out", str(out), "--force"]
    if cli.main(argv + (["--workers", str(workers)] if workers else [])) != 0:
        raise SystemExit(f"calibrate {name} failed")
    shutil.copyfile(out / "fitted.toml", PRESETS / f"{name}.toml")


def summary_lines(name: str) -> list[str]:
    """One preset's fit: status, cost, fitted values, unidentified parameters, targets and held-out met."""
    s = json.loads((EXAMPLES / name / "calibration.json").read_text())
    values = ", ".join(
        f"`{f['path']}` = {f['fitted']:.4g}" + ("" if f["sd"] is None else f" ± {f['sd']:.2g}") for f in s["free"]
    )
    lines = [
        f"- `{name}` ({s['plant']} plant, preset `{s['preset']}` underneath; {s['evaluations']} model runs in "
        f"{s['wall_time_s']:.0f} s on {s['workers']} workers, cost {s['cost_start']:.3g} → {s['cost_fitted']:.3g}): "
        f"{values}."
    ]
    comparison = s.get("comparison")
    if comparison:
        ranked = ", ".join(
            f"{r['name']} {r['bic']:.3g}" if "bic" in r else f"{r['name']} ({r['status']})"
            for r in comparison["hypotheses"]
        )
        line = f"  Hypotheses compared by BIC: {ranked}; the data support `{comparison['supported']}`"
        if comparison["delta_bic_to_next"] is not None:
            line += f" by {comparison['delta_bic_to_next']:.3g} ({comparison['evidence']} evidence)"
        favourite = held_out_favourite(comparison)
        if favourite is not None:
            line += "; the held-out predictions " + (
                "agree." if favourite == comparison["supported"] else f"favour `{favourite}`."
            )
        lines.append(line if line.endswith(".") else line + ".")
    unidentified = (s.get("identifiability") or {}).get("unidentified", [])
    if unidentified:
        lines.append(f"  Not identified by its targets: {', '.join(f'`{n}`' for n in unidentified)}.")
    for held in (False, True):
        rows = [(r["name"], t) for r in s["experiments"] if r["held_out"] == held for t in r["targets"]]
        if not rows:
            continue
        shown = "; ".join(
            f"{n} {t['metric']} not evaluated"
            if t["after"] is None
            else f"{n} {t['metric']} {t['after']:.3g} against {t['measured']:.3g} ± {t['sigma']:.2g} "
            f"({t['residual_after']:+.1f} σ{relative_miss(t) if abs(t['residual_after']) > WITHIN_SIGMA else ''})"
            for n, t in rows
        )
        lines.append(f"  {'Held out, predicted' if held else 'Fitted'}: {shown}.")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_write_option(parser)
    parser.add_argument("--summary-only", action="store_true", help="only rewrite the summary from the reports")
    parser.add_argument("--workers", type=int, help="worker processes of each fit (default: one per core)")
    parser.add_argument("names", nargs="*", choices=[[], *NAMES], help="the fits to make (default: all)")
    args = parser.parse_args()
    if not args.summary_only:
        for name in args.names or NAMES:
            fit(name, args.workers)
    block = "\n".join(line for name in NAMES for line in summary_lines(name))
    publish(block, args.write, "calibration")


if __name__ == "__main__":
    main()
