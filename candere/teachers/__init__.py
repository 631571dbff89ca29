"""Scripted teachers: PPO experts trained with stable-baselines3, committed with a manifest."""

from candere.teachers.expert import Teacher, UntrustedExpertError

__all__ = ["Teacher", "UntrustedExpertError"]
