"""Loading: stored Tune experiments -> one tidy frame (folders, dedup rules, column names)."""
