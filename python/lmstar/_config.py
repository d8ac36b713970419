"""Reading the TOML config files of ``lmstar data``, ``train`` and ``eval``, in one place.

``tomllib`` on Python >= 3.11, ``tomli`` before (a dependency there); an unreadable or
malformed file is one :class:`lmstar.InvalidInputError` naming it.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Dict, Union

from ._lmstar import InvalidInputError

if sys.version_info >= (3, 11):
    import tomllib as toml
else:  # pragma: no cover - Python 3.9/3.10
    try:
        import tomli as toml
    except ImportError:
        toml = None  # type: ignore[assignment]

__all__ = ["toml", "read_toml"]


def read_toml(path: Union[str, Path]) -> Dict[str, Any]:
    """The tables of the TOML file ``path``."""
    if toml is None:  # pragma: no cover - Python < 3.11 without tomli
        raise InvalidInputError(f"{path}: reading TOML configs on Python < 3.11 needs tomli: pip install tomli")
    try:
        with open(path, "rb") as f:
            return dict(toml.load(f))
    except OSError as e:
        raise InvalidInputError(f"{path}: cannot read the config: {e.strerror or e}") from None
    except toml.TOMLDecodeError as e:
        raise InvalidInputError(f"{path}: not valid TOML: {e}") from None
