"""Replace a generated block of a Markdown file: the text between ``<!-- NAME:start -->`` and
``<!-- NAME:end -->``, so that figures in the README come from the scripts that measure them."""

from __future__ import annotations

import argparse
import re
from pathlib import Path


def replace_block(path: Path, name: str, block: str) -> None:
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    text = path.read_text()
    pattern = re.compile(re.escape(start) + ".*?" + re.escape(end), re.S)
    if not pattern.search(text):
        raise SystemExit(f"{path}: no {start} ... {end} block to replace")
    path.write_text(pattern.sub(lambda _: f"{start}\n{block}\n{end}", text))


def add_write_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--write", type=Path, help="replace the block between the markers in this file")


def publish(block: str, write_to: Path | None, name: str) -> None:
    """Print the block, or with ``--write FILE`` put it between that file's markers ``name``."""
    if write_to is None:
        print(block)
    else:
        replace_block(write_to, name, block)
