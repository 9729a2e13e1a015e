"""Errors of the command line: bad input exits 2 with one line naming the problem."""

from __future__ import annotations

import functools
from typing import Any

from posture.exceptions import PostureError


class CliExit(Exception):
    """Leave the CLI with exit status ``code`` and the one-line ``message`` on stderr."""

    def __init__(self, code: int, message: str):
        self.code, self.message = code, message


def fail(exc: BaseException) -> None:
    """Exit 2 with the message of ``exc`` (bad input)."""
    raise CliExit(2, str(exc)) from exc


def one_line_errors(fn):  # noqa: ANN001, ANN202
    """Wrap a command so that bad input exits 2 with one line (typer keeps the options)."""

    @functools.wraps(fn)
    def command(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except PostureError as exc:
            fail(exc)

    return command
