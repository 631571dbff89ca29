"""Deprecated path of :mod:`candere.filters.noise_estimate` (moved, CHANGELOG.md), kept one release."""

from candere._moved import moved

__getattr__ = moved(__name__, "candere.filters.noise_estimate")
