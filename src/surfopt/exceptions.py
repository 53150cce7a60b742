"""User-facing errors.

Every mistake a user can make (a bad file, a bad option, an impossible budget) raises a
:class:`SurfoptError`. The CLI prints its message as one line and exits non-zero; anything else
that escapes is a bug and keeps its traceback.
"""

from __future__ import annotations

import os


class SurfoptError(Exception):
    """A problem with the user's input or options, reported as one line."""


class InputError(SurfoptError):
    """A problem with one named file.

    Parameters
    ----------
    path : str or os.PathLike
        The file at fault; it starts the message.
    problem : str
        What is wrong with it, in a few words.
    """

    def __init__(self, path: str | os.PathLike, problem: str):
        self.path = os.fspath(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class ParameterError(SurfoptError, ValueError):
    """An argument or option with an impossible value; the message names the argument."""
