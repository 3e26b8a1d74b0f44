"""``python -m hubrod_sweep``: see ``hubrod_sweep.cli``."""

import sys

from hubrod_sweep.cli import main

if __name__ == "__main__":
    sys.exit(main())
