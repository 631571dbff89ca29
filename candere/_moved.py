"""Old import paths of modules that moved into the stage folders (docs/package_map.md).

Each old module (``candere/domains.py``, ``candere/run.py``, ...) is now a two-line shim::

    from candere._moved import moved
    __getattr__ = moved(__name__, "candere.environments.domains")

Importing it emits a ``DeprecationWarning`` naming the new path; every name, private ones
included, is then looked up in the new module(s), so ``from candere.domains import
get_domain`` and ``candere.run.Run`` keep working for one release (CHANGELOG.md lists the
moves). Code inside the package imports the new paths (``tests/test_imports.py``).
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable

RENAMED = {"_WindowStats": "WindowStats", "_STREAMS": "STREAMS"}
"""Names that changed with the move (old -> new)."""


def moved(old: str, *new: str, warn: bool = True) -> Callable[[str], object]:
    """Warn that module ``old`` moved to ``new`` (the first is its main home) and return the
    module ``__getattr__`` that finds each old name in the new modules, in order.
    ``warn=False``: no warning (``python -m candere.run``, an entry point that stays)."""
    if warn:
        warnings.warn(f"{old} moved to {' and '.join(new)}; import from there "
                      f"({old} is removed in the next release)", DeprecationWarning, stacklevel=3)

    def __getattr__(name: str) -> object:
        for module in new:
            target = importlib.import_module(module)
            if hasattr(target, RENAMED.get(name, name)):
                return getattr(target, RENAMED.get(name, name))
        raise AttributeError(f"module {old!r} has no attribute {name!r} (it moved to {', '.join(new)})")

    return __getattr__
