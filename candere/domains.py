"""Deprecated path of :mod:`candere.environments.domains` and :mod:`candere.environments.inputs`
(moved, CHANGELOG.md), kept one release."""

from candere._moved import moved

__getattr__ = moved(__name__, "candere.environments.domains", "candere.environments.inputs")
