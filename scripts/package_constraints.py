"""The constraints ``scripts/setup.sh`` installs the package with: the tested stack
(``constraints.txt``) without torch and without the distributions torch requires.

torch is installed before the package (or is the environment's own, e.g. a GPU cluster's
build), so its pin, and the pins of what it requires (``sympy``, ``networkx``, ...), could only
make pip replace that torch or refuse it: torch 2.5.1 asks for ``sympy==1.13.1``, the tested
stack pins 1.14.0. What torch requires is read from the torch installed in the running
environment; without one, only the torch line is dropped.

    python scripts/package_constraints.py constraints.txt OUT
"""

from __future__ import annotations

import importlib.metadata
import re
import sys
from pathlib import Path

_NAME = re.compile(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)")


def normalise(name: str) -> str:
    """A distribution name in PEP 503 form: ``Typing_Extensions`` -> ``typing-extensions``."""
    return re.sub(r"[-_.]+", "-", name).lower()


def torch_requirements() -> set[str]:
    """The normalised names of what the installed torch requires (its extras left out);
    empty without torch."""
    try:
        requires = importlib.metadata.requires("torch") or []
    except importlib.metadata.PackageNotFoundError:
        return set()
    return {normalise(match.group(1)) for requirement in requires
            if "extra ==" not in requirement and (match := _NAME.match(requirement))}


def without(lines: list[str], names: set[str]) -> list[str]:
    """``lines`` of a constraints file minus those constraining one of ``names`` (normalised);
    comments and blank lines are kept."""
    kept = []
    for line in lines:
        match = _NAME.match(line)
        if match and not line.lstrip().startswith("#") and normalise(match.group(1)) in names:
            continue
        kept.append(line)
    return kept


def main(argv: list[str]) -> int:
    """Write ``argv[1]`` (the tested stack) to ``argv[2]`` without torch and its requirements."""
    if len(argv) != 3:
        print("usage: python scripts/package_constraints.py CONSTRAINTS OUT", file=sys.stderr)
        return 2
    source, out = Path(argv[1]), Path(argv[2])
    lines = source.read_text().splitlines(keepends=True)
    out.write_text("".join(without(lines, {"torch"} | torch_requirements())))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
