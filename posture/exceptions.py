"""Errors raised by posture.

Every error derives from :class:`PostureError`, so a caller can catch one type. Messages
name the offending field or value and, where there is a closed set, the valid choices.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


def _choices(valid: Iterable[str], limit: int = 12) -> str:
    names = sorted(valid)
    shown = ", ".join(names[:limit])
    if len(names) > limit:
        shown += f", ... ({len(names)} in all)"
    return shown


def _did_you_mean(name: str, valid: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(valid), n=3, cutoff=0.6)
    return f"did you mean {' or '.join(close)}? " if close else ""


class PostureError(Exception):
    """Base class of every error raised by posture."""


class InvalidInput(PostureError, ValueError):
    """A value given by the user is malformed or out of range."""


class HumanModelError(PostureError):
    """A human model cannot be found, parsed or built."""


class UnknownHuman(HumanModelError, KeyError):
    """The requested human model or preset does not exist.

    Attributes:
        name: The requested name.
        valid: The names that exist.
    """

    def __init__(self, name: str, valid: Iterable[str]):
        self.name = name
        self.valid = sorted(valid)
        super().__init__(
            f"unknown human '{name}'; valid choices: {_choices(self.valid)} "
            "(or a path to a .urdf or DH-table .toml file)"
        )

    def __str__(self) -> str:
        return str(self.args[0])


class FrameNotFound(PostureError, KeyError):
    """A frame name is not one of the human's frames.

    Attributes:
        frame: The requested frame name.
        valid: The frame names of the model.
    """

    def __init__(self, frame: str, valid: Iterable[str]):
        self.frame = frame
        self.valid = sorted(valid)
        super().__init__(
            f"unknown frame '{frame}'; {_did_you_mean(frame, self.valid)}"
            f"valid frames: {_choices(self.valid)}"
        )

    def __str__(self) -> str:
        return str(self.args[0])


class JointNotFound(PostureError, KeyError):
    """A joint name is not one of the human's joints.

    Attributes:
        joint: The requested joint name.
        valid: The joint names of the model.
    """

    def __init__(self, joint: str, valid: Iterable[str]):
        self.joint = joint
        self.valid = list(valid)
        super().__init__(
            f"unknown joint '{joint}'; {_did_you_mean(joint, self.valid)}"
            f"valid joints: {_choices(self.valid)}"
        )

    def __str__(self) -> str:
        return str(self.args[0])


class TaskFileError(InvalidInput):
    """A task (or study) file or mapping does not follow the schema.

    Attributes:
        field: Dotted path of the offending field (``goals.0.target``), or ``""``.
        source: The file the error came from, when there is one.
    """

    def __init__(self, message: str, field: str = "", source: str | None = None):
        self.field = field
        self.source = source
        where = f"{source}: " if source else ""
        at = f"{field}: " if field else ""
        super().__init__(f"{where}{at}{message}")


class SolverError(PostureError):
    """A solver failed in a way that is not a normal, reported stop."""


class SolverNotAvailable(SolverError):
    """The requested solver needs an optional dependency that is not installed."""


class TermDefinitionError(PostureError, TypeError):
    """A goal or cost-term class is defined wrongly (a missing method, a taken kind)."""
