"""The noise filter of an algorithm (:attr:`candere.algorithms.AlgorithmSpec.selection`) and
the ``filter/*`` metrics of one update (:mod:`candere.metrics`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from candere.algorithms import get_algorithm
from candere.filters.classifier import FeedbackClassifier
from candere.filters.classwise import ClassWiseFilter
from candere.filters.coteaching import CoTeachingFilter
from candere.filters.noise_estimate import NoiseRateEstimator
from candere.filters.noise_filter import NoiseFilter, PassThroughFilter, Selection, selection_metrics
from candere.filters.posterior import PosteriorFilter

if TYPE_CHECKING:
    from candere.config import RunConfig


def build_filter(config: RunConfig, classifier: FeedbackClassifier,
                 noise_rate: float | NoiseRateEstimator, peer: FeedbackClassifier | None = None
                 ) -> NoiseFilter:
    """The noise filter of the (resolved) config's algorithm, by its ``selection``
    (:data:`candere.algorithms.SELECTIONS`), around the pretrained ``classifier`` (and
    Co-teaching's second one, ``peer``); ``noise_rate``: the assumed p or its estimator."""
    spec = get_algorithm(config.algorithm)
    online = spec.online and config.classifier_online_data != "none"
    if spec.selection == "posterior":
        return PosteriorFilter(classifier, noise_rate)
    if spec.selection == "co_teaching":
        return CoTeachingFilter(classifier, peer, noise_rate, config.coteaching_warmup,
                                cross_training=online, online_lr=config.classifier_online_lr)
    kind = ClassWiseFilter if spec.selection == "class_wise" else NoiseFilter
    return kind(classifier, noise_rate, config.relabel_rate, relabel=spec.relabel, online=online,
                online_lr=config.classifier_online_lr)


def filter_metrics(noise_filter: NoiseFilter | PassThroughFilter, selection: Selection, stored: np.ndarray,
                   truth: np.ndarray) -> dict[str, float]:
    """The ``filter/*`` metrics of one minibatch update (metrics only): the truth-based quality
    of ``selection`` (:func:`candere.filters.noise_filter.selection_metrics`) and the filter's noise-rate
    estimate when it estimates one. ``stored``, ``truth``: the batch's labels ``(m,)``."""
    metrics = selection_metrics(selection, stored, truth)
    if noise_filter.estimator is not None:
        metrics["filter/estimated_noise"] = noise_filter.noise_rate
    return metrics
