"""Deprecated path of :mod:`candere.trials.configs` (moved, CHANGELOG.md), kept one release."""

from candere._moved import moved

__getattr__ = moved(__name__, "candere.trials.configs")
