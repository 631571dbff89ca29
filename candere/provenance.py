"""Which code produced a result: the git commit of the package's source tree.

Every Tune trial reports it (``source/commit`` in each result row) and ``python -m analysis``
warns when one experiment holds trials of more than one commit: a grid resumed after a code
change would otherwise mix two versions of the code without a trace.
"""

from __future__ import annotations

import functools
import subprocess
from pathlib import Path

COMMIT_KEY = "source/commit"
"""The result key (beside the metrics) holding the commit of the code that ran an iteration."""
UNKNOWN_COMMIT = "unknown"
"""The commit of an installed copy that is not a git checkout."""


@functools.cache
def source_commit() -> str:
    """``git rev-parse HEAD`` of the tree this package is imported from, with ``+dirty`` when
    tracked files differ from it; :data:`UNKNOWN_COMMIT` outside a git checkout."""
    root = Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return UNKNOWN_COMMIT
    return commit + ("+dirty" if dirty else "") if commit else UNKNOWN_COMMIT
