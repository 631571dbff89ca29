"""Deprecated path of :mod:`candere.runs.evaluation` (moved, CHANGELOG.md), kept one release."""

from candere._moved import moved

__getattr__ = moved(__name__, "candere.runs.evaluation", "candere.environments.episodes")
