"""The MovingAI benchmark maps and scenarios shipped inside the package.

Public benchmark data (Sturtevant, movingai.com; Stern et al. 2019), shipped with that
attribution (see ``data/movingai/README.md``): ``random-32-32-20``, ``room-32-32-4``,
``maze-32-32-2`` and ``maze-32-32-4`` with their ``random-k`` scenarios.
"""

from __future__ import annotations

import errno
from pathlib import Path
from typing import List, Optional, Union

from ._lmstar import LmstarIOError

__all__ = ["DATA_DIR", "data_path", "find_map", "shipped_maps", "shipped_scenarios"]

#: The folder holding the shipped ``.map`` and ``.scen`` files.
DATA_DIR: Path = Path(__file__).resolve().parent / "data" / "movingai"


def _listing(suffix: str) -> List[str]:
    if not DATA_DIR.is_dir():
        return []
    return sorted(p.name for p in DATA_DIR.iterdir() if p.suffix == suffix)


def data_path(name: str) -> Path:
    """The path of a shipped file, e.g. ``data_path("random-32-32-20.map")``.

    A name without a suffix is taken as a map (``"maze-32-32-2"`` -> ``maze-32-32-2.map``).
    Raises :class:`lmstar.LmstarIOError` (an ``OSError``) naming the shipped files when there
    is no such file.
    """
    if "/" in name or "\\" in name:
        raise LmstarIOError(errno.ENOENT, f"not a shipped file name: {name!r}", name)
    if not name.endswith((".map", ".scen", ".md")):
        name = name + ".map"
    path = DATA_DIR / name
    if not path.is_file():
        shipped = ", ".join(_listing(".map"))
        raise LmstarIOError(errno.ENOENT, f"no shipped file {name!r} (shipped maps: {shipped})", str(path))
    return path


def shipped_maps() -> List[str]:
    """The names (without ``.map``) of the shipped maps, sorted."""
    return [n[: -len(".map")] for n in _listing(".map")]


def shipped_scenarios(map_name: str) -> List[str]:
    """The file names of the shipped scenarios of a map (``"room-32-32-4"`` -> five files)."""
    if map_name.endswith(".map"):
        map_name = map_name[: -len(".map")]
    return [n for n in _listing(".scen") if n.startswith(map_name + "-")]


def find_map(map_file: str, next_to: Union[str, Path]) -> Optional[Path]:
    """Resolves the ``map_file`` a result or results file names: next to ``next_to`` (the file
    that names it), then from the working directory, then among the shipped maps (by file
    name). ``None`` when none exists."""
    if not map_file:
        return None
    candidates = [Path(next_to).resolve().parent / map_file, Path(map_file)]
    for c in candidates:
        if c.is_file():
            return c
    name = Path(map_file).name
    if name.endswith(".map") and name[: -len(".map")] in shipped_maps():
        return data_path(name)
    return None
