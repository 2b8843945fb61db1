"""``python -m purcell_twin.cli``: the purcell-twin command."""

import sys

from purcell_twin.cli import main

sys.exit(main())
