"""Markdown and LaTeX: one table helper and one number formatter (``markdown.py``), the
tables of tab:summary and the claims, ``report.md``, and comparing two outputs."""
