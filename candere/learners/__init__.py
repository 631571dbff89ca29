"""Learners that turn (filtered) feedback into a policy: Deep COACH and Deep TAMER."""

from candere.learners.coach import CoachLearner
from candere.learners.tamer import TamerLearner

__all__ = ["CoachLearner", "TamerLearner"]
