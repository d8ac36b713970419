"""Fixtures shared by the whole suite (all cells are (row, col))."""

from __future__ import annotations

import subprocess
import sys
from typing import Callable, List, Tuple

import numpy as np
import pytest

import lmstar


@pytest.fixture
def open_grid() -> np.ndarray:
    return np.ones((5, 5), dtype=bool)


@pytest.fixture(scope="session")
def shipped_random() -> Tuple[str, str]:
    return str(lmstar.data_path("random-32-32-20.map")), str(lmstar.data_path("random-32-32-20-random-1.scen"))


# The lmstar command line in a subprocess (used by tests/cli, tests/data, ...).
class Run:
    def __init__(self, proc: subprocess.CompletedProcess):
        self.code = proc.returncode
        self.out = proc.stdout
        self.err = proc.stderr

    def assert_bad_input(self, *words: str) -> str:
        """Exit 2, exactly one stderr line 'lmstar: error: ...', no traceback."""
        assert self.code == 2, (self.code, self.out, self.err)
        assert "Traceback" not in self.err and "Traceback" not in self.out
        lines = self.err.splitlines()
        assert len(lines) == 1, self.err
        assert lines[0].startswith("lmstar: error: "), lines[0]
        for w in words:
            assert w in lines[0], (w, lines[0])
        return lines[0]


@pytest.fixture
def lmstar_cli() -> Callable[..., Run]:
    def run(*args: str, cwd=None, timeout: float = 120) -> Run:
        cmd: List[str] = [sys.executable, "-m", "lmstar", *map(str, args)]
        return Run(subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=timeout))

    return run
