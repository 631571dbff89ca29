"""Deprecated path of :mod:`candere.runs.cli` (moved, CHANGELOG.md), kept one release."""

from candere._moved import moved

__getattr__ = moved(__name__, "candere.runs.cli")
