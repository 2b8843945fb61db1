"""The README's summary of the paper's results: ``purcell-twin reproduce`` on the defaults, and the verdict
lines of its report, section by section. ``--write README.md`` replaces the block between the markers."""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from readme_block import add_write_option, publish

from purcell_twin import cli


def verdicts(report: str) -> list[str]:
    """Each section's title and its bullet lines (the verdicts), as the report words them."""
    lines: list[str] = []
    for line in report.splitlines():
        if line.startswith("## "):
            lines += ["", f"**{line[3:]}**", ""]
        elif line.startswith("- "):
            lines.append(line)
    return lines[1:]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_write_option(parser)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "paper"
        if cli.main(["reproduce", "--out", str(out)]) != 0:
            raise SystemExit("reproduce failed")
        block = "\n".join(verdicts((out / "report.md").read_text()))
    publish(block, args.write, "paper-summary")


if __name__ == "__main__":
    main()
