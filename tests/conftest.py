"""Fixtures shared by the whole suite (all cells are (row, col))."""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Tuple

import numpy as np
import pytest

import lmstar
from tests.helpers import Run, run_cli


@pytest.fixture
def open_grid() -> np.ndarray:
    return np.ones((5, 5), dtype=bool)


@pytest.fixture(scope="session")
def shipped_random() -> Tuple[str, str]:
    return str(lmstar.data_path("random-32-32-20.map")), str(lmstar.data_path("random-32-32-20-random-1.scen"))


@pytest.fixture
def lmstar_cli() -> Callable[..., Run]:
    """The lmstar command line in a subprocess (:func:`tests.helpers.run_cli`)."""
    return run_cli


@pytest.fixture(scope="session")
def expert_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny expert data set (8 maps, N = 2..16, reproducible node limit), generated once."""
    from lmstar.dataset.generate import GenerateConfig, generate

    out = tmp_path_factory.mktemp("expert")
    cfg = GenerateConfig(maps=8, agents_min=2, agents_max=16, seed=11, time_limit=None, node_limit=50_000,
                         maps_per_shard=4)
    generate(cfg, out, workers=1, progress=False)
    return out
