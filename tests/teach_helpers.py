"""Helpers of the teaching tests: a small teaching config, a server in a thread, Chromium."""

from __future__ import annotations

import os
import shutil
import threading
import time
from contextlib import contextmanager

from candere.config import RunConfig

CHROMIUM = os.environ.get("CANDERE_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]
"""Flags for Debian's chromium on these machines (no network beyond the registries)."""

TEACH_SMALL = {"noise": 0.0, "assumed_noise": "estimate", "actor_hidden": (32,), "batch_size": 4,
               "eval_every": 20, "eval_episodes": 1, "classifier_pretrain_epochs": 5, "pretrain_size": 10,
               "steps": 400, "seed": 3}
"""A teaching run that learns from its 4th label on (batch 4) and reports every 20 steps."""


def teach_config(**changes) -> RunConfig:
    """:data:`TEACH_SMALL` with ``changes``."""
    return RunConfig.from_dict({**TEACH_SMALL, **changes})


def chromium_missing_reason() -> str | None:
    """Why the browser test cannot run here, or ``None``."""
    if shutil.which(CHROMIUM) is None and not os.path.exists(CHROMIUM):
        return f"{CHROMIUM} is missing and scripts/setup.sh could not install it (not root, or no apt-get)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the playwright package is not installed (pip install -e '.[test]')"
    return None


@contextmanager
def serve(app):
    """Serve ``app`` on 127.0.0.1 at a free port in a thread; yields the base URL."""
    import uvicorn

    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning",
                                           access_log=False))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            raise RuntimeError("the test server did not start")
        time.sleep(0.02)
    port = server.servers[0].sockets[0].getsockname()[1]
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(10)
