"""Deprecated path of :mod:`candere.environments.cartpole_vector` (moved, CHANGELOG.md), kept one release."""

from candere._moved import moved

__getattr__ = moved(__name__, "candere.environments.cartpole_vector")
