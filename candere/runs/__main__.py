"""``python -m candere.runs``: the same command as ``python -m candere.run``."""

import sys

from candere.runs.cli import main

if __name__ == "__main__":
    sys.exit(main())
