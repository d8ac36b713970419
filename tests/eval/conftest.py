"""Fixtures of the evaluation tests: tiny sweep configs and the command line in a subprocess."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any, Callable, Dict, List

import pytest

from lmstar.eval import EvalConfig, parse_config


def tiny_config(**overrides: Any) -> EvalConfig:
    """One shipped scenario (random-32-32-20 random-1), N = 1..5, two planners, eps 1."""
    data: Dict[str, Any] = {
        "name": "tiny",
        "test_sets": [{"name": "movingai", "source": "movingai", "maps": ["random-32-32-20"], "scenarios": 1}],
        "planners": ["mstar", "odrmstar"],
        "eps": [1.0],
        "agents": {"start": 1, "stop": 5},
        "time_limit": 5.0,
        "memory_limit_gb": 1.0,
        "grace_s": 5.0,
    }
    data.update(overrides)
    return parse_config(data, "tiny.toml")


class Run:
    """A finished ``lmstar`` subprocess."""

    def __init__(self, proc: subprocess.CompletedProcess):
        self.code, self.out, self.err = proc.returncode, proc.stdout, proc.stderr

    def error_line(self) -> str:
        """Asserts bad input (exit 2, one ``lmstar: error:`` line, no traceback); returns the line."""
        assert self.code == 2, (self.code, self.out, self.err)
        assert "Traceback" not in self.err
        lines = self.err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("lmstar: error: "), self.err
        return lines[0]


@pytest.fixture
def cli() -> Callable[..., Run]:
    def run(*args: Any, cwd: Any = None, timeout: float = 120) -> Run:
        cmd: List[str] = [sys.executable, "-m", "lmstar", *map(str, args)]
        return Run(subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=timeout))

    return run


@pytest.fixture
def write_toml(tmp_path: Path) -> Callable[[str, str], Path]:
    def write(text: str, name: str = "sweep.toml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return write
