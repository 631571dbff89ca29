"""Deprecated path of :mod:`candere.filters.classifier` (moved, CHANGELOG.md), kept one release."""

from candere._moved import moved

__getattr__ = moved(__name__, "candere.filters.classifier")
