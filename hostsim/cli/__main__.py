"""`python -m hostsim.cli ...`: the same as the `exohil` script."""

import sys

from hostsim.cli.main import main

# guarded: worker processes started by "spawn" (campaign pools, Dask) import this module
if __name__ == "__main__":
    sys.exit(main())
