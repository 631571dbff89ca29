"""The grid's progress line: fitted to the terminal's width, no remnants, ETA from the
recent rate."""

from __future__ import annotations

import io

from candere.tune.cli import build_parser
from candere.tune.progress import ProgressLine, format_progress


def _line(width: int | None) -> str:
    return format_progress("fig_exp1-local", 12, 30, 2, 16, 0, 43.2, 370.0, 482.0, width)


def test_full_wording_at_200_columns():
    text = _line(200)
    assert text == ("fig_exp1-local: 12/30 done, 2 running, 16 pending, 0 errored | 43% of env "
                    "steps | 6m10s elapsed, ETA 8m02s")
    assert _line(None) == text


def test_80_columns_fit_and_keep_the_eta():
    text = _line(80)
    assert len(text) <= 79 and text.endswith("ETA 8m02s")
    assert "12/30 done" in text and "43%" in text
    for width in (20, 40, 60):
        narrow = _line(width)
        assert len(narrow) <= width - 1 and narrow.endswith("8m02s")


def test_errored_trials_survive_the_short_wordings():
    text = format_progress("a-very-long-experiment-name-only-algorithm=candere_coach", 3, 30,
                           0, 25, 2, 10.0, 60.0, None, 40)
    assert len(text) <= 39 and "2 err" in text and text.endswith("ETA ?")


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


class _Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class _Trial:
    """What the line reads of a Tune trial."""

    def __init__(self, status: str, steps: int, planned: int = 10_000) -> None:
        self.status, self.config = status, {"steps": planned}
        self.last_result = {"env/steps": steps}


def test_refreshes_on_an_80_column_terminal_overwrite_without_remnants(monkeypatch):
    monkeypatch.setattr("candere.tune.progress.terminal_width", lambda stream: 80)
    stream, clock = _Terminal(), _Clock()
    progress = ProgressLine("fig_exp1-local", 3, 30_000, stream=stream, clock=clock)
    progress.setup()
    for second, steps in ((1, 0), (60, 3000), (120, 9000)):
        clock.now = float(second)
        progress._emit([_Trial("RUNNING", steps), _Trial("PENDING", 0)])
    writes = stream.getvalue().split("\r")[1:]
    assert len(writes) == 3 and all(len(w) == 79 for w in writes)  # padded: nothing left over
    assert all("ETA" in w for w in writes) and "\n" not in stream.getvalue()


def test_eta_follows_the_recent_rate():
    clock = _Clock()
    progress = ProgressLine("x", 1, 100_000, clock=clock, rate_window=300.0)
    progress.setup()
    progress.line([_Trial("RUNNING", 0, 100_000)])
    # 10 steps/s for 20 minutes, then 100 steps/s for the last 5 minutes.
    for minute in range(1, 21):
        clock.now = 60.0 * minute
        progress.line([_Trial("RUNNING", 600 * minute, 100_000)])
    steps = 12_000
    for minute in range(1, 6):
        clock.now = 1200.0 + 60.0 * minute
        steps += 6000
        text = progress.line([_Trial("RUNNING", steps, 100_000)])
    # 58,000 steps left at the recent 100 steps/s: 9m40s (the average since start would say 24m).
    assert text.endswith("ETA 9m40s"), text


def test_help_explains_every_field():
    text = build_parser().format_help()
    for field in ("12/30 done", "running", "pending", "errored", "% of env steps", "elapsed",
                  "ETA"):
        assert field in text.split("progress line", 1)[1], field
