"""The web viewer: inspect and steer postures live in the browser (viser).

``posture view TASK`` (or ``python -m posture.viewer TASK``) serves
:class:`~posture.viewer.app.ViewerApp` on http://127.0.0.1:8080: the human (meshes for
``full_body``, capsules for ``iowa15`` and other models), its goals with draggable controls
that re-solve the task warm-started from the current posture, the obstacles, and panels for
the method, cost weights, anthropometry, cost terms, goal errors, ergonomic scores and joint
limits. ``--study results.sqlite`` adds a reach study's targets
(:mod:`~posture.viewer.study_view`), ``--motion traj.json`` a motion's playback
(:mod:`~posture.viewer.motion_view`).

Needs the ``viewer`` extra (``pip install posture[viewer]``: viser).
"""

from __future__ import annotations

from typing import Any

__all__ = ["PortInUse", "ViewerApp", "build_viewer", "view_command"]


def __getattr__(name: str) -> Any:
    # Lazy: ``import posture.viewer`` must not start viser (the CLI imports the command).
    if name == "ViewerApp":
        from posture.viewer.app import ViewerApp

        return ViewerApp
    if name == "PortInUse":
        from posture.viewer.server import PortInUse

        return PortInUse
    if name in ("build_viewer", "view_command"):
        from posture.viewer import commands

        return getattr(commands, name)
    raise AttributeError(f"module 'posture.viewer' has no attribute {name!r}")
