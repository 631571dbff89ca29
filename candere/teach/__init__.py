"""A person as the teacher: a web page whose key presses feed the run's feedback channel.

``python -m candere.teach`` serves the page (:mod:`candere.teach.app`) over a teaching
session (:mod:`candere.teach.session`) whose feedback source is a :class:`HumanTeacher`
(:mod:`candere.teach.human`); every label is recorded (:mod:`candere.teachers.record`).
"""

from candere.teach.human import HumanTeacher, TeachError

__all__ = ["HumanTeacher", "TeachError"]
