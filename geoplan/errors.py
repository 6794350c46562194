"""The one exception hierarchy of geoplan.

Invalid input raises a :class:`ProblemError` (exit code 2 on the command line), a results
folder that cannot be written an :class:`OutputError` and a results file that cannot be read
back a :class:`ResultsError` (exit code 2 too); numerical failure is never an exception but a
result with a status (exit code 3).
"""

from __future__ import annotations

import reprlib
from numbers import Integral


class GeoplanError(Exception):
    """Root of every error geoplan raises on purpose."""


class ProblemError(GeoplanError, ValueError):
    """Invalid problem or robot description: names the file, the key, the value and what is allowed.

    ``str(error)`` is one line: ``FILE: KEY: VALUE: WHAT`` (parts that do not apply are left out).
    """

    def __init__(self, what: str, *, file: str | None = None, key: str | None = None,
                 value: object = None, has_value: bool = False):
        self.what = what
        self.file = file
        self.key = key
        self.value = value
        self.has_value = has_value
        super().__init__(self._line())

    def _line(self) -> str:
        parts = []
        if self.file:
            parts.append(str(self.file))
        if self.key:
            parts.append(self.key)
        if self.has_value:
            parts.append(f"got {short(self.value)}")
        parts.append(self.what)
        return ": ".join(parts).replace("\n", " ")


class OutputError(GeoplanError, OSError):
    """Results cannot be written: ``str(error)`` is one line, ``FOLDER: cannot write the results
    there (WHY)``."""


class ResultsError(GeoplanError, ValueError):
    """A results file that cannot be read back (a damaged or hand-edited folder): ``str(error)``
    is one line, ``FILE: WHY``."""


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxdict, _REPR.maxstring, _REPR.maxother = 3, 8, 8, 60, 60


def short(value: object, limit: int = 60) -> str:
    """``value`` as written in a message: a bounded repr, cut at ``limit`` characters (a value
    built of YAML aliases can be enormous)."""
    text = _REPR.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def in_one_line(value: object) -> str:
    """:func:`short` on one line, its runs of white space single spaces (numpy arrays print over
    several lines): the value as a ValueError of the Python API names it."""
    return " ".join(short(value).split())


def is_number(value) -> bool:
    """Whether ``value`` is an int or a float (a bool is not): a number given to the Python API
    or read back from JSON."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def whole_count(name: str, value) -> int:
    """``value`` if it is a whole number of at least 1 (bools are not), else a ValueError naming
    ``name``: a count of samples or processes given to the Python API."""
    if isinstance(value, bool) or not isinstance(value, Integral) or value < 1:
        raise ValueError(f"{name}: got {value!r}: must be a whole number of at least 1")
    return value


def instance_of(name: str, value, kind: type, how: str):
    """``value`` if it is a ``kind``, else a TypeError naming ``name``, the value and ``how`` to
    make one: an argument of the Python API's stages."""
    if not isinstance(value, kind):
        raise TypeError(f"{name}: got {in_one_line(value)} ({type(value).__name__}): "
                        f"must be a geoplan {kind.__name__} ({how})")
    return value
