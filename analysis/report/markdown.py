"""The one Markdown table helper and the one number formatter of every table the analysis
writes (``report.md``, ``summary.md``, the studies' ``.md`` files).

Number rule (:func:`number`): a missing value (``None``, NaN, +-inf) is ``-``; a value of
absolute size 10 or more is a whole number (``312``, ``1234``, ``-57``); a smaller one has 3
significant digits (``0.0123``, ``1.23``, ``0.95``). Tables never print exponents for the
sizes they hold (returns up to thousands, p-values down to 1e-4 read as ``0.0001``; smaller
ones as ``1e-05``, Python's ``g``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

MISSING = "-"
"""A cell without a number."""


def number(value: object, signed: bool = False) -> str:
    """``value`` (a float, an int, a NumPy scalar or ``None``) as a table cell, by the module's
    rule: ``-`` when missing or infinite, whole from 10 on, 3 significant digits below;
    ``signed``: a ``+`` before a positive value (a change)."""
    if value is None:
        return MISSING
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return str(value)
    if not math.isfinite(x):
        return MISSING
    text = f"{x:.0f}" if abs(x) >= 10 else f"{x:.3g}"
    return f"+{text}" if signed and x > 0 else text


def interval(point: object, low: object, high: object) -> str:
    """``"312 [250, 371]"``: a point estimate and its interval, each by :func:`number`; the
    point alone when the interval is missing (one seed), ``-`` when the point is."""
    if number(point) == MISSING:
        return MISSING
    if number(low) == MISSING and number(high) == MISSING:
        return number(point)
    return f"{number(point)} [{number(low)}, {number(high)}]"


def cell(text: object) -> str:
    """``text`` made safe for one table cell: ``|`` escaped, line breaks as spaces."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    """A Markdown table: one header row, the ``|---|`` rule, then one line per row (each cell
    through :func:`cell`; format numbers with :func:`number` first). Ends with a newline."""
    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"
