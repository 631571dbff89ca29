"""Deprecated path of :mod:`candere.environments.grid_observation` (moved, CHANGELOG.md), kept one release."""

from candere._moved import moved

__getattr__ = moved(__name__, "candere.environments.grid_observation")
