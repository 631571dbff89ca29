"""Stages 2-3, the teacher's labels and where they are kept: the feedback channel (frequency,
budget, clean start: :mod:`candere.feedback.channel`), the noise models and the one a config
names (:mod:`candere.feedback.noise`, :mod:`candere.feedback.noise_setup`), the buffer of
feedback events (:mod:`candere.feedback.buffer`) and the noise-free pretraining datasets
(:mod:`candere.feedback.datasets`).

``candere.feedback`` was the channel's module: its names (``FeedbackChannel``,
``ScriptedTeacher``, ...) still resolve here for one release, with a ``DeprecationWarning``
(:mod:`candere._moved`); import them from :mod:`candere.feedback.channel`.
"""


def __getattr__(name: str) -> object:
    """The old ``candere.feedback`` module's names, from :mod:`candere.feedback.channel`."""
    if name.startswith("__"):
        raise AttributeError(name)
    import importlib
    import warnings

    channel = importlib.import_module("candere.feedback.channel")
    if not hasattr(channel, name):
        raise AttributeError(f"module 'candere.feedback' has no attribute {name!r}")
    warnings.warn(f"candere.feedback.{name} moved to candere.feedback.channel.{name}; import from "
                  "there (the old path is removed in the next release)", DeprecationWarning, stacklevel=2)
    return getattr(channel, name)
