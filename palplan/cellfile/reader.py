"""Typed, strict access to a TOML document: every value checked, every error naming the file,
the field and the reason, and every field the document has but nobody asked for named too."""

from __future__ import annotations

import codecs
import difflib
import math
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from palplan.bounded_read import UnreadableFile, read_bounded
from palplan.errors import CellError
from palplan.work_limits import MAX_CELL_BYTES, MAX_CELL_EXTENT_M, MAX_COUNT

_FIELD_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_-]*)((?:\[[0-9]+\])*)")
_FIELD_INDEX = re.compile(r"\[([0-9]+)\]")
_SHOWN_DIGITS = 20  # an integer with more digits is quoted in errors by its size only
_SHOWN_CHARACTERS = 80  # a value quoted in an error is cut after this many characters
_SUGGESTION_CUTOFF = 0.6  # difflib's similarity ratio from which a known name is offered as the one meant




def near_miss(key: str, table: dict[str, Any], parent: tuple[str | int, ...]) -> str:
    """For a missing key: the key of the same table the file has instead, if one is spelt nearly so."""
    near = difflib.get_close_matches(key, [k for k in table if isinstance(k, str)], 1, _SUGGESTION_CUTOFF)
    return f" (the file has {field_name((*parent, near[0]))}: a typo?)" if near else ""


def field_path(field: str) -> tuple[str | int, ...]:
    """"table.key", "array[i].key", "list[i][j]" -> ("table", "key"), ("array", i, "key"), ("list", i, j);
    ValueError if malformed (an index is ASCII digits in closed brackets)."""
    path: list[str | int] = []
    for part in field.split("."):
        match = _FIELD_PART.fullmatch(part)
        if match is None:
            raise ValueError(f"{field!r} is not a field name (table.key or array[index].key)")
        path.append(match.group(1))
        path.extend(int(index) for index in _FIELD_INDEX.findall(match.group(2)))
    return tuple(path)


def field_name(path: tuple[str | int, ...]) -> str:
    """The inverse of field_path."""
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else part)
    return text


class TomlReader:
    """Typed access to one TOML document, raising CellError with the dotted field name. It
    remembers every field it was asked for, so that the fields nobody asked for can be named
    (unknown_fields): a misspelt key is an error, not a default silently used."""

    def __init__(self, path: str, data: dict[str, Any]) -> None:
        self.path = path
        self.data = data
        self._asked: set[tuple[str | int, ...]] = set()

    def fail(self, field: str, reason: str) -> CellError:
        return CellError(self.path, field, reason)

    def table(self, field: str) -> dict[str, Any]:
        value = self._lookup(field)
        if not isinstance(value, dict):
            raise self.fail(field, "must be a table")
        return value

    def _lookup(self, field: str) -> Any:
        path = field_path(field)
        self._asked.add(path)
        node: Any = self.data
        for depth, part in enumerate(path):
            if isinstance(part, int):
                if not isinstance(node, list) or part >= len(node):
                    raise self.fail(field, "missing")
            elif not isinstance(node, dict) or part not in node:
                raise self.fail(field, "missing" + near_miss(part, node if isinstance(node, dict) else {},
                                                               path[:depth]))
            node = node[part]
        return node

    def unknown_fields(self) -> list[str]:
        """Every field of the document that was never asked for, each with the nearest known name."""
        found: list[str] = []
        known = {asked[:depth] for asked in self._asked for depth in range(1, len(asked) + 1)}
        self._walk(self.data, (), known, found)
        return found

    def _walk(self, node: Any, path: tuple[str | int, ...], known: set[tuple[str | int, ...]],
              found: list[str]) -> None:
        """known: every field asked for and every table above one."""
        tables = isinstance(node, dict) or (isinstance(node, list) and any(isinstance(v, dict) for v in node))
        if path in self._asked and not tables:
            return  # a value read whole (a number, a list of numbers)
        if path and path not in known:
            found.append(f"{field_name(path)}: unknown field" + self._suggestion(path))
            return
        items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
        for key, value in items:
            self._walk(value, (*path, key), known, found)

    def _suggestion(self, path: tuple[str | int, ...]) -> str:
        """The known field nearest in spelling: first beside it, then anywhere in the document."""
        key = path[-1]
        if not isinstance(key, str):
            return ""
        siblings = {asked[len(path) - 1] for asked in self._asked
                    if len(asked) >= len(path) and asked[:len(path) - 1] == path[:-1]}
        elsewhere = sorted({field_name(asked) for asked in self._asked if asked and asked[-1] == key})
        if elsewhere:
            return f" (did you mean {elsewhere[0]}? A key after a [table] header belongs to that table)"
        near = difflib.get_close_matches(key, sorted(s for s in siblings if isinstance(s, str)), 1,
                                         _SUGGESTION_CUTOFF)
        return f" (did you mean {field_name((*path[:-1], near[0]))}?)" if near else ""

    def has(self, field: str) -> bool:
        try:
            self._lookup(field)
        except CellError:
            return False
        return True

    def string(self, field: str) -> str:
        value = self._lookup(field)
        if not isinstance(value, str) or not value:
            raise self.fail(field, f"must be a non-empty string, got {shown(value)}")
        return value

    def subset(self, field: str, allowed: tuple[str, ...]) -> frozenset[str]:
        value = self._lookup(field)
        if not isinstance(value, list) or any(v not in allowed for v in value) or len(set(value)) != len(value):
            raise self.fail(field, f"must be a list of distinct names among {', '.join(repr(a) for a in allowed)}, "
                                   f"got {shown(value)}")
        return frozenset(value)

    def boolean(self, field: str) -> bool:
        value = self._lookup(field)
        if not isinstance(value, bool):
            raise self.fail(field, f"must be true or false, got {shown(value)}")
        return value

    def number(self, field: str, *, positive: bool = False, min_value: float | None = None,
               max_value: float | None = None) -> float:
        value = self._lookup(field)
        return check_number(self, field, value, positive, min_value, max_value)

    def integer(self, field: str, *, min_value: int = 0, max_value: int = MAX_COUNT) -> int:
        value = self._lookup(field)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(field, f"must be an integer, got {shown(value)}")
        if value < min_value:
            raise self.fail(field, f"must be at least {min_value}, got {shown(value)}")
        if value > max_value:
            raise self.fail(field, f"must be at most {max_value}, got {shown(value)}")
        return value

    def vector(self, field: str, length: int, *, positive: bool = False, min_value: float | None = None,
               max_value: float | None = None) -> np.ndarray:
        value = self._lookup(field)
        if not isinstance(value, list) or len(value) != length:
            raise self.fail(field, f"must be a list of {length} numbers, got {shown(value)}")
        return np.array([check_number(self, f"{field}[{i}]", v, positive, min_value, max_value)
                         for i, v in enumerate(value)], dtype=float)

    def point(self, field: str) -> np.ndarray:
        """A position in the cell (m), each coordinate within MAX_CELL_EXTENT_M of the origin."""
        return self.vector(field, 3, min_value=-MAX_CELL_EXTENT_M, max_value=MAX_CELL_EXTENT_M)

    def sizes(self, field: str) -> np.ndarray:
        """Three lengths (m), each positive and at most MAX_CELL_EXTENT_M."""
        return self.vector(field, 3, positive=True, max_value=MAX_CELL_EXTENT_M)


def fractions(reader: TomlReader, field: str, may_be_empty: bool = False) -> tuple[float, ...]:
    value = reader._lookup(field)
    if not isinstance(value, list) or not (value or may_be_empty):
        what = "a list" if may_be_empty else "a non-empty list"
        raise reader.fail(field, f"must be {what} of numbers in (0, 1], got {shown(value)}")
    return tuple(check_number(reader, f"{field}[{i}]", v, True, None, 1.0) for i, v in enumerate(value))


def signed_fractions(reader: TomlReader, field: str) -> tuple[float, ...]:
    """A list (maybe empty) of non-zero numbers in [-1, 1]: zero is always tried."""
    value = reader._lookup(field)
    if not isinstance(value, list):
        raise reader.fail(field, f"must be a list of numbers in [-1, 1], got {shown(value)}")
    numbers = tuple(check_number(reader, f"{field}[{i}]", v, False, -1.0, 1.0) for i, v in enumerate(value))
    if any(n == 0.0 for n in numbers):
        raise reader.fail(field, "must not list 0 (a line's top without acceleration is always tried)")
    return numbers


def increasing_positive(reader: TomlReader, field: str) -> tuple[float, ...]:
    value = reader._lookup(field)
    if not isinstance(value, list):
        raise reader.fail(field, f"must be a list of numbers, got {shown(value)}")
    numbers = [check_number(reader, f"{field}[{i}]", v, True, None, None) for i, v in enumerate(value)]
    if any(b <= a for a, b in zip(numbers, numbers[1:])):
        raise reader.fail(field, f"must increase, got {shown(value)}")
    return tuple(numbers)


def rate_range(reader: TomlReader, field: str) -> tuple[float, float]:
    """[lowest, highest]: 0 < lowest <= 1 <= highest (the old clock, rate 1, must lie within)."""
    value = reader._lookup(field)
    if not isinstance(value, list) or len(value) != 2:
        raise reader.fail(field, f"must be [lowest, highest], got {shown(value)}")
    lowest = check_number(reader, f"{field}[0]", value[0], True, None, 1.0)
    highest = check_number(reader, f"{field}[1]", value[1], True, 1.0, None)
    return lowest, highest


def check_number(reader: TomlReader, field: str, value: Any, positive: bool,
                 min_value: float | None, max_value: float | None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise reader.fail(field, f"must be a number, got {shown(value)}")
    try:
        number = float(value)
    except OverflowError:
        raise reader.fail(field, f"is out of range: {shown(value)}") from None
    if not math.isfinite(number):
        raise reader.fail(field, f"must be finite, got {shown(value)}")
    if positive and number <= 0.0:
        raise reader.fail(field, f"must be positive, got {shown(value)}")
    if min_value is not None and number < min_value:
        raise reader.fail(field, f"must be at least {min_value}, got {shown(value)}")
    if max_value is not None and number > max_value:
        raise reader.fail(field, f"must be at most {max_value}, got {shown(value)}")
    return number


def shown(value: Any) -> str:
    """A value as an error quotes it: whole if short, else its start and its size."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10 ** _SHOWN_DIGITS:
        return f"an integer of {len(str(abs(value)))} digits"
    text = repr(value)
    return text if len(text) <= _SHOWN_CHARACTERS else f"{text[:_SHOWN_CHARACTERS]}... ({len(text)} characters)"


def read_toml(path: str | Path) -> tuple[bytes, dict[str, Any]]:
    """A TOML file's bytes and its data; CellError naming the file if it cannot be read or parsed."""
    name = str(path)
    try:
        raw = read_bounded(path, MAX_CELL_BYTES)
    except UnreadableFile as exc:
        raise CellError(name, "(file)", str(exc)) from None
    if raw.startswith(codecs.BOM_UTF8):
        raise CellError(name, "(file)", "starts with a byte-order mark (BOM), which TOML does not allow: "
                                         "save it as UTF-8 without one")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CellError(name, "(file)", f"is not UTF-8 text (byte {exc.start}): TOML files are UTF-8") from None
    try:
        return raw, tomllib.loads(text)
    except ValueError as exc:  # TOMLDecodeError, or an integer too long for Python to convert
        raise CellError(name, "(file)", f"is not valid TOML: {exc}") from None
