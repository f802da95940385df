"""The project's exception types.

Every failure a user can cause (a bad file, an unmappable skeleton, a parameter out of range)
raises one of these, so that the command line can print one line and the viewer a dialog.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import Any, Literal, overload

__all__ = ["MotionViewerError", "MotionFormatError", "MappingError", "ParameterError"]


class MotionViewerError(Exception):
    """Base of every error motionviewer raises on purpose."""


class MotionFormatError(MotionViewerError):
    """A motion file could not be read.

    Parameters
    ----------
    message : str
        What is wrong.
    path : str or None
        The file.
    line : int or None
        1-based line number where the problem is, when it is known.
    expected : str or None
        What the reader expected to find there.
    """

    def __init__(self, message: str, path: str | os.PathLike[str] | None = None, line: int | None = None,
                 expected: str | None = None) -> None:
        self.message = message
        self.path = None if path is None else str(path)
        self.line = line
        self.expected = expected
        super().__init__(self._format())

    def _format(self):
        where = ""
        if self.path is not None:
            where = self.path
            if self.line is not None:
                where += f":{self.line}"
            where += ": "
        elif self.line is not None:
            where = f"line {self.line}: "
        text = where + self.message
        if self.expected:
            text += f" (expected {self.expected})"
        return text


class MappingError(MotionViewerError):
    """A skeleton could not be mapped onto the canonical joints.

    Parameters
    ----------
    message : str
        What is wrong.
    missing : sequence of str
        Canonical joints that could not be placed.
    """

    def __init__(self, message: str, missing: Iterable[str] = ()) -> None:
        self.missing = tuple(missing)
        super().__init__(message)


class ParameterError(MotionViewerError, ValueError):
    """A parameter is outside its allowed range; the message states the range."""


# with integer=True the value comes back an int (callers use it as a count), so say so to type checkers
@overload
def check_range(name: str, value: Any, low: float | None = ..., high: float | None = ..., *,
                integer: Literal[True], low_open: bool = ...) -> int: ...


@overload
def check_range(name: str, value: Any, low: float | None = ..., high: float | None = ..., *,
                integer: bool = ..., low_open: bool = ...) -> float: ...


def check_range(name: str, value: Any, low: float | None = None, high: float | None = None, *,
                integer: bool = False, low_open: bool = False) -> float:
    """Validate a scalar parameter and return it as float or int.

    Raises
    ------
    ParameterError
        With a message that states the allowed range.
    """
    import math

    rng = f"{'(' if low_open else '['}{'-inf' if low is None else low}, {'inf' if high is None else high}]"
    kind = "an integer" if integer else "a number"
    try:
        if isinstance(value, bool):
            raise TypeError
        v = int(value) if integer else float(value)
        if integer and v != value:
            raise TypeError
    except (TypeError, ValueError, OverflowError):  # OverflowError: int(inf) for k = inf
        raise ParameterError(f"{name} must be {kind} in {rng}, got {_short(value)}") from None
    if not integer and not math.isfinite(v):
        raise ParameterError(f"{name} must be a finite number in {rng}, got {_short(value)}")
    if (low is not None and (v < low or (low_open and v == low))) or (high is not None and v > high):
        raise ParameterError(f"{name} must be in {rng}, got {_short(value)}")
    return v


def _short(value) -> str:
    # a 5,000-digit seed must not become a 5,000-character message (nor hit int's str limit)
    try:
        text = repr(value)
    except ValueError:
        return "a number of more than 4300 digits"
    return text if len(text) <= 40 else text[:20] + f"...({len(text)} characters)"
