"""Runs the lmstar command line in a subprocess."""

from __future__ import annotations

import subprocess
import sys
from typing import Callable, List

import pytest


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
