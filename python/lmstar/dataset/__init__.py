"""Expert data: generation, storage, samples, statistics and test sets (no torch).

- :mod:`lmstar.dataset.generate`: ``lmstar data generate`` (local processes or Ray), resumable.
- :mod:`lmstar.dataset.shards`: the Parquet shard format of solved instances.
- :mod:`lmstar.dataset.samples`: per-agent training samples rebuilt from shards, the split by map.
- :mod:`lmstar.dataset.stats`: ``lmstar data stats``.
- :mod:`lmstar.dataset.testsets`: ``lmstar data testsets``, the evaluation test sets.

``open_splits`` is re-exported here because training configs name it as
``lmstar.dataset:open_splits`` (the default ``data.source``).
"""

from .samples import open_splits

__all__ = ["open_splits"]
