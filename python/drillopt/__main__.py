"""``python -m drillopt``: the command line interface (see :mod:`drillopt.cli`)."""

import sys

from drillopt.cli import main

if __name__ == "__main__":
    sys.exit(main())
