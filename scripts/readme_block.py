"""Replace a generated block of a Markdown file: the text between ``<!-- NAME:start -->`` and
``<!-- NAME:end -->``, so that figures in the README come from the scripts that measure them."""

from __future__ import annotations

import re
from pathlib import Path


def replace_block(path: Path, name: str, block: str) -> None:
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    text = path.read_text()
    pattern = re.compile(re.escape(start) + ".*?" + re.escape(end), re.S)
    if not pattern.search(text):
        raise SystemExit(f"{path}: no {start} ... {end} block to replace")
    path.write_text(pattern.sub(lambda _: f"{start}\n{block}\n{end}", text))
