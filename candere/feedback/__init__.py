"""Stages 2-3, the teacher's labels and where they are kept: the feedback channel (frequency,
budget, clean start: :mod:`candere.feedback.channel`), the noise models and the one a config
names (:mod:`candere.feedback.noise`, :mod:`candere.feedback.noise_setup`), the buffer of
feedback events (:mod:`candere.feedback.buffer`) and the noise-free pretraining datasets
(:mod:`candere.feedback.datasets`).
"""
