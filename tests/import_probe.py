"""Run code in a fresh interpreter and report which watched modules it loaded.

Shared by the tests that promise an import stays light (no Ray, torch or gymnasium where the
folder rules say so): each would otherwise repeat the subprocess boilerplate.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_fresh(code: str, watched: Sequence[str]) -> tuple[list[str], list[str]]:
    """Run ``code`` with ``python -c`` at the repository root; returns ``(printed lines, the
    names of ``watched`` found in sys.modules afterwards, sorted)``."""
    probe = f"\nimport sys as _sys\nprint(sorted(m for m in {tuple(watched)!r} if m in _sys.modules))\n"
    out = subprocess.run([sys.executable, "-c", code + probe], cwd=ROOT, capture_output=True,
                         text=True, check=True, timeout=180,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}).stdout.splitlines()
    loaded = out[-1].strip("[]").replace("'", "").split(", ") if out[-1] != "[]" else []
    return out[:-1], [m for m in loaded if m]
