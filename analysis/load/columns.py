"""The column vocabulary of the analysis frames (:mod:`analysis.load.results` builds them)."""

from __future__ import annotations

from tune_configs.figures import CONDITION_KEYS

STEP = "env/steps"
"""The metric used as the x axis; it becomes the ``step`` column."""

ID_COLUMNS = ("experiment", "trial_id", *CONDITION_KEYS, "seed")
"""Columns that identify a trial (one seed of one condition) in every frame."""

LONG_COLUMNS = (*ID_COLUMNS, "step", "metric", "value")
"""Columns of the tidy long frame."""
