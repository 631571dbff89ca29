"""Claims: the paper's claims as data (``paper.py``), the check kinds and verdicts, the
statistics behind each verdict, and tab:summary's cells."""
