"""Give the memory an evaluation freed back to the operating system.

An evaluation plays ``2 x S x eval_episodes`` episodes in lockstep; in LunarLander those are
Gymnasium Box2D environments whose steps allocate and free many small blocks in C. glibc's
``malloc`` keeps freed blocks in the process heap for reuse, and between evaluations the heap
fragments, so a trial's resident memory grew with every evaluation: a 10-seed LunarLander
CANDERE-COACH run at the local preset from 0.5 GB after 1,000 steps to 1.0 GB after 6,000 (about
4 GB by 30,000), a 30-seed trial to 14 GB, where Ray's memory monitor kills workers. The freed
memory was not leaked: ``malloc_trim(0)`` after each evaluation keeps the same run near 0.5 GB
(docs/performance.md, "Memory"). Nothing computed changes.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools


@functools.cache
def _malloc_trim():
    """glibc's ``malloc_trim``, or ``None`` where the C library has none (macOS, musl)."""
    name = ctypes.util.find_library("c")
    if name is None:
        return None
    try:
        return ctypes.CDLL(name).malloc_trim
    except (OSError, AttributeError):
        return None


def release_freed_heap() -> bool:
    """Return the heap's free pages to the operating system (glibc's ``malloc_trim(0)``);
    ``True`` if it ran, ``False`` where the C library has no such call."""
    trim = _malloc_trim()
    if trim is None:
        return False
    trim(0)
    return True
