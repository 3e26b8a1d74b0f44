"""``python -m hubrod_sweep``: see ``hubrod_sweep.cli``."""

import logging
import sys

from hubrod_sweep.cli import main

if __name__ == "__main__":
    status = main()
    # the run has said all it has to say: a dask future dropped while the cluster closed
    # (a close that timed out) must not print a traceback as the interpreter exits
    logging.getLogger("asyncio").setLevel(logging.CRITICAL + 1)
    sys.exit(status)
