"""The expert data set on disk: Parquet shards of solved (and unsolved) instances.

One row per instance: the map, the starts and goals, the expert's joint path and the solver's
statistics. Observations are not stored; :mod:`lmstar.dataset.samples` rebuilds them from these rows.
Cells are ``(row, col)``. Columns:

- ``map_index`` (int64), ``p`` (float64, the map's obstacle probability), ``n`` (int32 agents);
- ``status``: ``solved``, ``timeout``, ``node_limit``, ``expansion_limit``, ``memory_limit``,
  ``infeasible`` (the expert's result),
  ``no_instance`` (the generator found no valid instance with ``n`` agents on this map) or
  ``skipped`` (a smaller ``n`` of this map failed, so larger ones were not attempted);
- ``height``, ``width`` (int32) and ``map`` (binary, ``height * width`` bytes, 1 = free,
  row-major);
- ``starts``, ``goals``: ``2 n`` int16 values ``r0, c0, r1, c1, ...``;
- ``steps`` (int32, ``T + 1`` time steps, 0 unless solved) and ``paths``: ``steps * n * 2``
  int16 values, time-major (every agent's path padded with its goal to the makespan);
- ``soc``, ``sum_of_loss``, ``makespan`` (null unless solved), ``soc_lb``, ``expanded``,
  ``generated``, ``max_collision_set``, ``conflicts`` (int64) and ``runtime_s`` (float64).

Shards are written to a temporary name and renamed, so a shard file is either complete or
absent. A shard that cannot be read raises :class:`lmstar.LmstarIOError` naming the file.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np
import numpy.typing as npt

from .._lmstar import LmstarIOError

__all__ = ["SCHEMA_VERSION", "SHARD_GLOB", "shard_name", "write_shard", "read_shard", "list_shards", "paths_array"]

#: Version of the row layout (stored in every shard's metadata).
SCHEMA_VERSION = "lmstar-expert-1"
#: Shard file names.
SHARD_GLOB = "shard-*.parquet"

_INT64 = ("soc", "sum_of_loss", "makespan", "soc_lb", "expanded", "generated", "max_collision_set", "conflicts")


def _schema() -> Any:
    import pyarrow as pa

    fields = [
        ("map_index", pa.int64()), ("p", pa.float64()), ("n", pa.int32()), ("status", pa.string()),
        ("height", pa.int32()), ("width", pa.int32()), ("map", pa.binary()),
        ("starts", pa.list_(pa.int16())), ("goals", pa.list_(pa.int16())),
        ("steps", pa.int32()), ("paths", pa.list_(pa.int16())),
    ]
    fields += [(name, pa.int64()) for name in _INT64]
    fields.append(("runtime_s", pa.float64()))
    return pa.schema(fields, metadata={"lmstar_schema": SCHEMA_VERSION})


def shard_name(index: int) -> str:
    """The file name of shard ``index``."""
    return f"shard-{index:05d}.parquet"


def write_shard(path: Path, rows: Sequence[Dict[str, Any]]) -> None:
    """Writes ``rows`` (dicts with the columns above) to ``path`` atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = _schema()
    columns = {f.name: [row.get(f.name) for row in rows] for f in schema}
    table = pa.table(columns, schema=schema)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    pq.write_table(table, tmp, compression="zstd")
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)


def read_shard(path: Path, columns: Optional[List[str]] = None) -> Any:
    """Reads a shard as a ``pyarrow.Table`` (``columns``: only those).

    Raises:
        LmstarIOError: the file is missing, truncated, corrupt or not an lmstar shard.
    """
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path, columns=columns)
    except FileNotFoundError:
        raise
    except Exception as e:  # pyarrow raises ArrowInvalid / OSError for damaged files
        raise LmstarIOError(f"{path}: not a readable Parquet shard ({e}); delete it to regenerate its maps") from None
    meta = table.schema.metadata or {}
    if meta.get(b"lmstar_schema") != SCHEMA_VERSION.encode():
        raise LmstarIOError(f"{path}: not an lmstar expert shard (schema {meta.get(b'lmstar_schema')!r})")
    return table


def list_shards(directory: Path) -> List[Path]:
    """The shard files of a data-set folder, in order."""
    return sorted(Path(directory).glob(SHARD_GLOB))


def paths_array(flat: Sequence[int], steps: int, n: int) -> npt.NDArray[np.int64]:
    """A row's ``paths`` column as a ``(steps, n, 2)`` int64 array."""
    return np.asarray(flat, dtype=np.int64).reshape(steps, n, 2)


def grid_array(blob: bytes, height: int, width: int) -> npt.NDArray[np.bool_]:
    """A row's ``map`` column as an ``(height, width)`` bool grid (True = free)."""
    return np.frombuffer(blob, dtype=np.uint8).reshape(height, width).astype(bool)
