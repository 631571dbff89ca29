"""What a run sums between two reports: the per-update and per-episode metrics, and the seconds
of each timed part (``time/*``, :mod:`candere.metrics`)."""

from __future__ import annotations

import time

NAN = float("nan")

TIME_PARTS = ("env", "update", "filter", "eval")
"""The timed parts of a report window: ``time/<part>_seconds`` (:mod:`candere.metrics`)."""


class WindowStats:
    """Sums of the per-update and per-episode metrics since the last report, and the seconds
    spent in each of :data:`TIME_PARTS`."""

    def __init__(self):
        self.sums: dict[str, float] = {}
        self.counts: dict[str, int] = {}
        self.seconds = dict.fromkeys(TIME_PARTS, 0.0)
        self.started = time.perf_counter()

    def lap(self, part: str, since: float) -> float:
        """Add the seconds from ``since`` (a ``time.perf_counter()`` value) to now to ``part``;
        returns now, the start of the next lap."""
        now = time.perf_counter()
        self.seconds[part] += now - since
        return now

    def time_metrics(self, elapsed: float, scale: float = 1.0) -> dict[str, float]:
        """``time/window_seconds`` (``elapsed``) and ``time/<part>_seconds``, times ``scale``
        (a seed's share of a batched run's seconds: ``1 / S``)."""
        return {"time/window_seconds": elapsed * scale,
                **{f"time/{part}_seconds": value * scale for part, value in self.seconds.items()}}

    def add(self, values: dict[str, float]) -> None:
        for key, value in values.items():
            if value == value:  # skip NaN
                self.sums[key] = self.sums.get(key, 0.0) + value
                self.counts[key] = self.counts.get(key, 0) + 1

    def mean(self, key: str) -> float:
        return self.sums[key] / self.counts[key] if self.counts.get(key) else NAN
