"""The studies beside the figures and claims, each in the registry (``registry.py``) with what
results it needs."""
