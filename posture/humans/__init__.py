"""Human models: the :class:`Human`, its forward kinematics, loading and anthropometric scaling.

Modules, lowest layer first: :mod:`~posture.humans.dh` (a Pinocchio model from a
Denavit-Hartenberg table), :mod:`~posture.humans.anthropometry` (bodies, de Leva 1996 tables,
presets), :mod:`~posture.humans.scaling` (a model scaled to a body),
:mod:`~posture.humans.kinematics` (:class:`Kinematics`), :mod:`~posture.humans.human`
(:class:`Human`) and :mod:`~posture.humans.loading` (:func:`load_human`, the catalogue).

Example:
    >>> from posture.humans import load_human
    >>> load_human("female_p5").body.sex
    'female'
"""

from __future__ import annotations

from posture.humans.human import Human
from posture.humans.kinematics import Kinematics
from posture.humans.loading import (
    HumanSpec,
    catalogue,
    data_dir,
    example_robot_data_file,
    load_human,
    scale_human,
)

__all__ = [
    "Human",
    "HumanSpec",
    "Kinematics",
    "catalogue",
    "data_dir",
    "example_robot_data_file",
    "load_human",
    "scale_human",
]
