"""Scores and statistics: per-seed scores of a curve, across-seed estimates and tests, the
statistics beside the Welch rule, curves across seeds."""
