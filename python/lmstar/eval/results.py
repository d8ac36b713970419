"""The results file of a sweep: JSON lines, one row per instance, appended and fsync'ed.

A kill can leave a torn last line (no newline); :func:`repair` cuts it off so a resumed sweep
appends cleanly. Any other malformed line is an error naming the file and the line number.
:func:`read_rows` also reads a gzip-compressed file (``results.jsonl.gz``, as the archived
sweeps under docs/experiments store their rows).
"""

from __future__ import annotations

import gzip
import json
import os
from pathlib import Path
from typing import IO, Any, Dict, List, Optional, Sequence, Union

from .._lmstar import InvalidInputError
from .rows import REQUIRED_FIELDS, STATUSES, EvalRow

__all__ = ["ResultsWriter", "read_rows", "repair", "REQUIRED_FIELDS", "STATUSES"]



def repair(path: Union[str, Path]) -> Optional[str]:
    """Removes a torn last line (one without a final newline) from a results file.

    Returns a note saying what was cut, or ``None`` when the file was whole or missing.
    """
    p = Path(path)
    if not p.is_file():
        return None
    data = p.read_bytes()
    if not data or data.endswith(b"\n"):
        return None
    keep = data.rfind(b"\n") + 1
    with open(p, "r+b") as f:
        f.truncate(keep)
        f.flush()
        os.fsync(f.fileno())
    line = data[:keep].count(b"\n") + 1
    return f"{p}: removed a torn last line {line} ({len(data) - keep} bytes) left by an interrupted run"


def read_rows(path: Union[str, Path], required: Sequence[str] = REQUIRED_FIELDS) -> List[Dict[str, Any]]:
    """Reads every row of a results file; blank lines are skipped.

    A path ending in ``.gz`` is read through gzip (the stored rows of an archived sweep).

    Raises :class:`lmstar.InvalidInputError` naming the file and line of the first row that is
    not a JSON object with the ``required`` fields and a known status.
    """
    p = Path(path)
    try:
        if p.suffix == ".gz":
            with gzip.open(p, "rt", encoding="utf-8") as f:
                text = f.read()
        else:
            text = p.read_text(encoding="utf-8")
    except (OSError, EOFError) as e:  # EOFError: a truncated .gz
        raise InvalidInputError(f"{p}: cannot read the results: {getattr(e, 'strerror', None) or e}") from None
    except UnicodeDecodeError as e:
        raise InvalidInputError(f"{p}: not UTF-8 text: {e}") from None
    rows: List[Dict[str, Any]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as e:
            raise InvalidInputError(f"{p}:{number}: malformed row (not JSON: {e.msg})") from None
        if not isinstance(row, dict):
            raise InvalidInputError(f"{p}:{number}: malformed row (expected a JSON object)")
        missing = [k for k in required if k not in row]
        if missing:
            raise InvalidInputError(f"{p}:{number}: malformed row (missing {', '.join(missing)})")
        if row["status"] not in STATUSES:
            raise InvalidInputError(f"{p}:{number}: malformed row (unknown status {row['status']!r})")
        if not isinstance(row["agents"], int) or isinstance(row["eps"], bool) or \
                not isinstance(row["eps"], (int, float)):
            raise InvalidInputError(f"{p}:{number}: malformed row (agents must be an integer, eps a number)")
        row["_line"] = number
        rows.append(row)
    return rows


class ResultsWriter:
    """Appends rows to a results file, each flushed and fsync'ed before :meth:`write` returns."""

    def __init__(self, path: Union[str, Path]):
        self.path = Path(path)
        self._file: IO[str] = open(self.path, "a", encoding="utf-8")

    def write(self, row: EvalRow) -> None:
        """Appends one row as a single line."""
        self._file.write(json.dumps(row.to_json(), sort_keys=False) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        """Closes the file."""
        self._file.close()

    def __enter__(self) -> "ResultsWriter":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
