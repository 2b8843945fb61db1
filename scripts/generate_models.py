"""Regenerate models/ (robot MJCF, scene MJCF, mesh assets) from a resolved parameter set."""

from __future__ import annotations

import argparse

from purcell_twin.settings import config
from twin.mjcf import MODELS_DIR, write_models


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--preset", default=config.DEFAULT_PRESET)
    parser.add_argument("--params", action="append", default=[], metavar="FILE.toml")
    args = parser.parse_args()
    for path in write_models(config.load(args.preset, args.params)):
        print(path.relative_to(MODELS_DIR.parent))


if __name__ == "__main__":
    main()
