"""Fixtures of the evaluation tests: tiny sweep configs (the command line is the ``lmstar_cli`` fixture)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Dict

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


@pytest.fixture
def write_toml(tmp_path: Path) -> Callable[[str, str], Path]:
    def write(text: str, name: str = "sweep.toml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return write
