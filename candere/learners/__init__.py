"""Learners that turn (filtered) feedback into a policy: Deep COACH and Deep TAMER."""

from candere.learners.coach import CoachLearner

__all__ = ["CoachLearner"]
