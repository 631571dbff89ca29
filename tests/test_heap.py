"""candere.runs.heap: freed heap memory goes back to the operating system after evaluations."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

import pytest

from candere.runs import heap

glibc = pytest.mark.skipif(not sys.platform.startswith("linux") or heap._malloc_trim() is None,
                           reason="malloc_trim is glibc's")


def resident_mb() -> float:
    """This process's resident set (VmRSS), in MiB."""
    with open(f"/proc/{os.getpid()}/status") as status:
        for line in status:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS in /proc/self/status")


@glibc
def test_freed_blocks_below_a_live_one_go_back_only_after_the_trim():
    libc = ctypes.CDLL(ctypes.util.find_library("c"))
    libc.malloc.restype = ctypes.c_void_p
    libc.free.argtypes = [ctypes.c_void_p]
    blocks = [libc.malloc(4096) for _ in range(50_000)]  # 200 MB of blocks below the mmap threshold
    for block in blocks:
        ctypes.memset(block, 1, 4096)  # touched, so resident
    pin = libc.malloc(4096)  # a live block above them keeps free() from shrinking the heap's top
    for block in blocks:
        libc.free(block)
    before = resident_mb()
    assert heap.release_freed_heap() is True
    after = resident_mb()
    libc.free(pin)
    assert before - after > 150, (before, after)


def test_without_a_c_library_trim_the_release_is_a_no_op(monkeypatch):
    monkeypatch.setattr(heap, "_malloc_trim", lambda: None)
    assert heap.release_freed_heap() is False


@pytest.mark.parametrize("batched", [False, True])
def test_every_evaluation_releases_the_freed_heap(monkeypatch, cartpole_teacher, batched):
    from candere.config import RunConfig
    from candere.runs import batched as batched_module
    from candere.runs import run as run_module

    calls = []
    module = batched_module if batched else run_module
    monkeypatch.setattr(module, "release_freed_heap", lambda: calls.append(1) or True)
    config = RunConfig.from_dict({"domain": "cartpole", "algorithm": "deep_coach", "steps": 20,
                                  "eval_every": 10, "eval_episodes": 2, "actor_hidden": [8],
                                  "batch_size": 4, "seed": 0})
    run = (batched_module.BatchedRun(config, [0, 1], cartpole_teacher) if batched
           else run_module.Run(config, teacher=cartpole_teacher))
    run.evaluate()
    run.evaluate()
    assert len(calls) == 2
