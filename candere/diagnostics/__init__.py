"""Diagnostics: tools that measure a part of the method in isolation (not used by a run).

- :mod:`candere.diagnostics.classifier_shift`: how well the pretrained noise-filter
  classifier labels its own pretraining states against the states an agent visits
  (``python -m candere.diagnostics.classifier_shift``).
"""
