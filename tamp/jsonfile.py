"""Reading JSON input within the limits of :mod:`tamp.limits`, with one-line errors.

Every way a file can be unreadable ends as a :class:`~tamp.scene.SceneError` naming the file:
too large, not UTF-8, malformed, nested too deeply, or a number literal too long to be a
measurement (Python would otherwise raise ``OverflowError`` converting it to a float, or
``ValueError`` past its integer-string limit). ``NaN`` and ``Infinity`` parse, so that the
scene's own checks name the key that holds them.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from tamp.limits import MAX_FILE_BYTES, MAX_JSON_DEPTH, MAX_NUMBER_CHARS


class JsonInputError(ValueError):
    """The text is not JSON this project reads; the message is one line."""


def _check_length(literal: str) -> None:
    if len(literal) > MAX_NUMBER_CHARS:
        raise JsonInputError(f"a number literal has {len(literal)} characters (limit "
                             f"{MAX_NUMBER_CHARS}): {literal[:20]}...")


def _parse_int(literal: str) -> int:
    _check_length(literal)
    return int(literal)


def _parse_float(literal: str) -> float:
    _check_length(literal)
    return float(literal)


def _depth(value: Any) -> int:
    """Nesting depth of parsed JSON, iteratively (the value may be as deep as the parser went)."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            children = item.values()
        elif isinstance(item, list):
            children = item
        else:
            continue
        deepest = max(deepest, depth)
        if deepest > MAX_JSON_DEPTH:
            return deepest
        stack.extend((child, depth + 1) for child in children
                     if isinstance(child, dict | list))
    return deepest


def parse_json(text: str) -> Any:
    """Parse JSON text; raise :class:`JsonInputError` with one line saying what is wrong."""
    try:
        data = json.loads(text, parse_int=_parse_int, parse_float=_parse_float)
    except json.JSONDecodeError as exc:
        raise JsonInputError(f"malformed JSON: {exc.msg} at line {exc.lineno} column "
                             f"{exc.colno}") from None
    except RecursionError:
        raise JsonInputError(f"JSON nested too deeply (limit {MAX_JSON_DEPTH} levels)") from None
    if _depth(data) > MAX_JSON_DEPTH:
        raise JsonInputError(f"JSON nested too deeply (limit {MAX_JSON_DEPTH} levels)")
    return data


def read_text(path: Path, limit: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of ``path``; raise :class:`JsonInputError` (without the path) if not.

    Raises
    ------
    JsonInputError
        Unreadable, larger than ``limit`` bytes, or not UTF-8.
    """
    try:
        with path.open("rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise JsonInputError(f"cannot read ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise JsonInputError(f"file larger than the limit of {limit:,} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise JsonInputError(f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
                             f"{exc.start})") from None


def read_json(path: str | Path) -> Any:
    """Read and parse a JSON file; raise :class:`JsonInputError` whose message names it."""
    path = Path(path)
    try:
        return parse_json(read_text(path))
    except JsonInputError as exc:
        raise JsonInputError(f"{path}: {exc}") from None
