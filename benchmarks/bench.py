"""Speed and scale measurements of auvctl (the same as ``auvctl bench``).

Usage: ``python benchmarks/bench.py [--json] [--quick]``. See :mod:`auvctl.bench` for what is
measured and the targets it is reported against.
"""

import sys

from auvctl.bench import main

if __name__ == "__main__":
    sys.exit(main())
