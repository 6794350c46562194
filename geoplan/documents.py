"""Reading YAML documents safely, and typed access to their keys with one-line errors.

Shared by problem files and robot files: a safe loader (no tags that build objects) that also
rejects keys given twice, and a reader whose every check raises a ProblemError naming the file,
the key path (``timing.velocity[2]``), the value and what is allowed.
"""

from __future__ import annotations

import difflib
import math
from pathlib import Path

import numpy as np
import yaml

from . import expressions
from .errors import ProblemError

MAX_DEPTH = 20  # levels of nesting a document may have (problem files need 4)


class _UniqueKeys:
    """A loader mixin: a key given twice is an error, not a silent overwrite."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, (list, dict, set)):
                raise yaml.constructor.ConstructorError(
                    None, None, "a key must be a name or a number, not a list or a mapping",
                    key_node.start_mark)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key '{key}' given twice", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


class _UniqueKeyLoader(_UniqueKeys, yaml.SafeLoader):
    """PyYAML's safe loader, rejecting repeated keys; its messages are the clearer."""


class _FastUniqueKeyLoader(_UniqueKeys, getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """The same on PyYAML's C parser where it is built (13x faster); a document it rejects is
    read again by _UniqueKeyLoader for the message."""


def read_yaml(file: str):
    """The document in a YAML file, safely loaded (no tags that build objects); ProblemError."""
    try:
        text = Path(file).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ProblemError("no such file", file=file) from None
    except IsADirectoryError:
        raise ProblemError("is a directory, not a problem file", file=file) from None
    except UnicodeDecodeError as error:
        raise ProblemError(f"not UTF-8 text (byte {error.object[error.start]:#04x} at offset {error.start}): "
                           "save it as UTF-8", file=file) from None
    except OSError as error:
        raise ProblemError(f"cannot be read ({error.__class__.__name__})", file=file) from None
    too_deep = ProblemError(f"invalid YAML: nested more than {MAX_DEPTH} levels deep", file=file)
    try:
        try:
            data = yaml.load(text, Loader=_FastUniqueKeyLoader)
        except yaml.YAMLError:
            data = yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None) or getattr(error, "context_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(error, "problem", None) or "malformed"
        raise ProblemError(f"invalid YAML{where}: {problem}", file=file) from None
    except RecursionError:
        raise too_deep from None
    if _depth(data) > MAX_DEPTH:
        raise too_deep
    if data is None:
        raise ProblemError("the file is empty; expected a mapping of problem keys", file=file)
    return data


def _depth(data) -> int:
    """Levels of nesting of lists and mappings in ``data`` (0 for a plain value), counted without
    recursion, each container once (YAML aliases share them), up to MAX_DEPTH + 1."""
    deepest, stack, seen = 0, [(data, 0)], set()
    while stack:
        value, level = stack.pop()
        if isinstance(value, (list, dict)) and id(value) not in seen:
            seen.add(id(value))
            if level >= MAX_DEPTH:
                return level + 1
            children = value.values() if isinstance(value, dict) else value
            stack.extend((child, level + 1) for child in children)
            deepest = max(deepest, level + 1)
    return deepest


class Reader:
    """Typed access to a parsed document, raising ProblemError with the key path."""

    def __init__(self, file: str | None):
        self.file = file
        self.files_read: list[tuple[str, Path]] = []  # (key, file) of every file :meth:`path` named

    def fail(self, key: str, value, what: str):
        raise ProblemError(what, file=self.file, key=key or None, value=value, has_value=True)

    def mapping(self, data, key: str, required=(), optional=()):
        if not isinstance(data, dict):
            self.fail(key, data, "expected a mapping of keys")
        allowed = tuple(required) + tuple(optional)
        for name in data:
            if name not in allowed:
                close = difflib.get_close_matches(str(name), allowed, n=1)
                hint = f"did you mean '{close[0]}'? " if close else ""
                raise ProblemError(f"unknown key; {hint}allowed: {', '.join(allowed)}",
                                   file=self.file, key=join_key(key, str(name)))
        for name in required:
            if name not in data:
                raise ProblemError("missing required key", file=self.file, key=join_key(key, name))

    def text(self, value, key: str) -> str:
        if not isinstance(value, str):
            self.fail(key, value, "expected a string")
        return value

    def path(self, value, key: str) -> Path:
        """A file named by a string, relative to this document's folder (or the working one)."""
        path = (Path(self.file).parent if self.file else Path(".")) / self.text(value, key)
        self.files_read.append((key, path))
        return path

    def boolean(self, value, key: str) -> bool:
        if not isinstance(value, bool):
            self.fail(key, value, "expected true or false")
        return value

    def choice(self, value, key: str, options: dict):
        if not isinstance(value, str) or value not in options:
            self.fail(key, value, f"expected one of: {', '.join(options)}")
        return options[value]

    def number(self, value, key: str, low=None, high=None, low_open=False, unit="") -> float:
        """A finite number; strings such as '1e-8' (PyYAML's reading of 1e-8) are coerced."""
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            self.fail(key, value, "expected a number")
        if isinstance(value, str):
            try:
                value = expressions.evaluate(value)
            except ValueError:
                self.fail(key, value, "expected a number")
        x = float(value)
        if not math.isfinite(x):
            self.fail(key, value, "expected a finite number")
        if low is not None and (x <= low if low_open else x < low):
            self.fail(key, value, f"must be {'>' if low_open else '>='} {low:g}{unit}")
        if high is not None and x > high:
            self.fail(key, value, f"must be <= {high:g}{unit}")
        return x

    def angle(self, value, key: str) -> float:
        """A number or a safe expression such as 'pi/6' [rad]."""
        if isinstance(value, str):
            try:
                value = expressions.evaluate(value)
            except ValueError as error:
                self.fail(key, value, f"{error}; expected {expressions.ALLOWED}")
        return self.number(value, key)

    def integer(self, value, key: str, low: int, high: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, value, f"expected a whole number from {low} to {high}")
        if not low <= value <= high:
            self.fail(key, value, f"must be from {low} to {high}")
        return value

    def vector(self, value, key: str, length: int, element) -> np.ndarray:
        if not isinstance(value, list) or len(value) != length:
            self.fail(key, value, f"expected a list of {length} values")
        return np.array([element(v, f"{key}[{i + 1}]") for i, v in enumerate(value)], dtype=float)

    def names(self, value, key: str, allowed) -> tuple[str, ...]:
        """A list of distinct names, each one of ``allowed`` (may be empty)."""
        if not isinstance(value, list):
            self.fail(key, value, f"expected a list of names from: {', '.join(allowed)}")
        for i, name in enumerate(value):
            if name not in allowed:
                self.fail(f"{key}[{i + 1}]", name, f"expected one of: {', '.join(allowed)}")
        if len(set(value)) != len(value):
            self.fail(key, value, "a name is listed twice")
        return tuple(value)

    def joints(self, value, key: str, n: int) -> tuple[int, ...]:
        """1-based joint numbers, distinct, within 1..n; returned 0-based, in the given order."""
        if not isinstance(value, list) or not value:
            self.fail(key, value, f"expected a non-empty list of joint numbers 1..{n}")
        for i, j in enumerate(value):
            self.integer(j, f"{key}[{i + 1}]", 1, n)
        if len(set(value)) != len(value):
            self.fail(key, value, "a joint is listed twice")
        return tuple(j - 1 for j in value)


def join_key(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key
