"""``python -m candere.runs``: one run in the foreground (:mod:`candere.runs.cli`)."""

import sys

from candere.runs.cli import main

if __name__ == "__main__":
    sys.exit(main())
