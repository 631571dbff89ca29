"""``python -m candere.tune``: see :mod:`candere.tune.cli`."""

import sys

from candere.tune.cli import main

if __name__ == "__main__":
    sys.exit(main())
