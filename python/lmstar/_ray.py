"""Connecting to a Ray cluster, for ``lmstar data generate --ray`` and ``lmstar eval --ray``."""

from __future__ import annotations

from typing import Any

from ._lmstar import InvalidInputError

__all__ = ["connect"]


def connect(address: str) -> Any:
    """The ``ray`` module, initialised for ``address`` (``HOST:PORT`` of a cluster, or ``local``
    for a Ray instance of this process); one line naming the ``ray`` extra when Ray is missing."""
    try:
        import ray
    except ImportError:
        raise InvalidInputError("--ray needs Ray: pip install 'lmstar[ray]'") from None
    if not ray.is_initialized():
        ray.init(address=None if address == "local" else address, log_to_driver=False,
                 include_dashboard=False, configure_logging=False)
    return ray
