"""Fixtures shared by the whole suite (all cells are (row, col))."""

from __future__ import annotations

from typing import Tuple

import numpy as np
import pytest

import lmstar


@pytest.fixture
def open_grid() -> np.ndarray:
    return np.ones((5, 5), dtype=bool)


@pytest.fixture(scope="session")
def shipped_random() -> Tuple[str, str]:
    return str(lmstar.data_path("random-32-32-20.map")), str(lmstar.data_path("random-32-32-20-random-1.scen"))
