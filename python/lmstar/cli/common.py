"""What every ``lmstar`` command shares: the one-line error convention and the argument types.

Bad input exits with status 2 and one ``lmstar: error: ...`` line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import re
import sys
from typing import Any, Mapping, NoReturn, Optional

from ..shipped import find_input, find_map

__all__ = ["UsageError", "Parser", "fail", "os_error_text", "input_file", "number", "positive_float", "inflation",
           "int_at_least", "positive_int", "nonnegative_int", "probability", "seed", "result_map", "memory_size",
           "format_bytes", "MEMORY_LIMIT_HELP"]


class UsageError(Exception):
    """Bad command-line input found after parsing (reported like an argparse error)."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one ``lmstar: error: ...`` line and exit 2."""

    def error(self, message: str) -> NoReturn:
        fail(f"{message} (see '{self.prog} --help')")


def fail(message: str) -> NoReturn:
    one_line = " ".join(str(message).split())
    sys.stderr.write(f"lmstar: error: {one_line}\n")
    sys.exit(2)


def os_error_text(e: OSError) -> str:
    """An ``OSError`` as one line for people: ``FILE: reason``, without Python's ``[Errno N]``."""
    if not e.strerror:
        return str(e)
    text = str(e.strerror)
    return text if e.filename is None or str(e.filename) in text else f"{e.filename}: {text}"


def number(text: str) -> float:
    """A float argument, or argparse's one-line "not a number" error."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def positive_float(text: str) -> float:
    value = number(text)
    if not (value > 0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def nonnegative_float(text: str) -> float:
    value = number(text)
    if not (value >= 0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


def slack(text: str) -> float:
    """A number >= 0, ``inf`` included (a fallback slack)."""
    value = number(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be a number >= 0 or inf, got {text}")
    return value


def inflation(text: str) -> float:
    value = number(text)
    if not (value >= 1.0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"the inflation eps must be a finite number >= 1, got {text}")
    return value


def int_at_least(text: str, minimum: int, what: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text}")
    return value


def positive_int(text: str) -> int:
    return int_at_least(text, 1, "a positive integer")


def nonnegative_int(text: str) -> int:
    return int_at_least(text, 0, "an integer >= 0")


_SUFFIXES = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}
_SIZE = re.compile(r"^\s*(\d+(?:\.\d*)?|\.\d+)\s*([KMGT])?(?:i?B)?\s*$", re.IGNORECASE)


def memory_size(text: str) -> Optional[int]:
    """A memory size: bytes, or a number with a K, M, G or T suffix (base 1024; a trailing B or
    iB is allowed: ``8G``, ``512MiB``, ``1.5g``); ``none`` or ``inf`` is no limit (``None``)."""
    if text.strip().lower() in ("none", "inf", "unlimited"):
        return None
    m = _SIZE.match(text)
    value = float(m.group(1)) * _SUFFIXES[(m.group(2) or "").upper()] if m else 0.0
    if not (m and value >= 1 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"not a memory size: {text!r} (give bytes, or a number with K, M, G or T, "
                                         "base 1024, such as 8G; or none)")
    return int(value)


def format_bytes(n: Optional[int]) -> str:
    """Bytes as people read them (``8 GiB``, ``512 MiB``); ``none`` for ``None``."""
    if n is None:
        return "none"
    for unit, size in (("TiB", 1 << 40), ("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n} B"


def _memory_limit_help() -> str:
    from ..planner import DEFAULT_MEMORY_LIMIT

    here = f" ({format_bytes(DEFAULT_MEMORY_LIMIT)} here)" if DEFAULT_MEMORY_LIMIT is not None else ""
    return ("limit on the search graph's memory: bytes or K/M/G/T (base 1024), e.g. 8G, or none; reaching it "
            f"is a 'memory_limit' result (default: half the physical memory{here})")


#: The --memory-limit help text (states the default).
MEMORY_LIMIT_HELP = _memory_limit_help()


def probability(text: str) -> float:
    value = number(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {text}")
    return value


def seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 0 <= value < 2**64:
        raise argparse.ArgumentTypeError(f"must be in [0, 2^64), got {text}")
    return value


def input_file(path: str, kind: str) -> str:
    """A map or scenario argument (``kind`` ``"map"`` or ``"scenario"``) resolved by
    :func:`lmstar.shipped.find_input`: the file at ``path`` when there is one, else the shipped
    file of that name; a :class:`UsageError` naming the file when neither exists."""
    found = find_input(path, kind)
    if found is None:
        where = "" if any(sep in path for sep in "/\\") else f" nor a shipped {kind} of that name"
        raise UsageError(f"no such {kind} file: {path} (no such file from the working directory{where}; "
                         "'lmstar maps' lists the shipped maps and scenarios)")
    return str(found)


def result_map(result_path: str, result: Mapping[str, Any], explicit: Optional[str]) -> str:
    """The map of a ``result.txt``: ``explicit`` (``-m``) when given, else the file's
    ``map_file`` resolved by :func:`lmstar.shipped.find_map`."""
    if explicit is not None:
        return input_file(explicit, "map")
    map_file = result.get("map_file")
    if not map_file:
        raise UsageError(f"{result_path} has no map_file; pass the map with -m")
    found = find_map(str(map_file), result_path)
    if found is None:
        raise UsageError(f"{result_path}: map_file {map_file!r} not found next to the result, in the working "
                         "directory or among the shipped maps; pass the map with -m")
    return str(found)
