"""Deprecated path of :mod:`candere.runs.run` (moved, CHANGELOG.md), kept one release."""

from candere._moved import moved

__getattr__ = moved(__name__, "candere.runs.run", "candere.seeding", "candere.feedback.noise_setup",
                    "candere.learners.build", "candere.filters.build", "candere.runs.window",
                    warn=__name__ != "__main__")


if __name__ == "__main__":  # python -m candere.run stays the entry point
    import sys

    from candere.runs.cli import main

    sys.exit(main())
