"""Fixtures of the learning tests: tiny training configs on the synthetic source."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Callable, Dict

import pytest

REPO = Path(__file__).resolve().parents[2]


def tiny_tables(**sections: Dict[str, Any]) -> Dict[str, Dict[str, Any]]:
    """Config tables of a seconds-long run: cpu-tiny on 600 synthetic samples, one process."""
    tables: Dict[str, Dict[str, Any]] = {
        "model": {"preset": "cpu-tiny"},
        "data": {"dir": "600", "test_fraction": 0.25, "seed": 3, "source": "tests.train.synthetic:open_splits"},
        "optim": {"batch_size": 32, "epochs": 2, "lr": 0.003},
        "train": {"seed": 7, "num_workers": 0, "log_every": 4, "checkpoint_every": 0, "threads": 1},
    }
    for name, values in sections.items():
        tables.setdefault(name, {}).update(values)
    return tables


def toml_text(tables: Dict[str, Dict[str, Any]]) -> str:
    """Minimal TOML writer for flat tables of str / int / float / list values."""
    def value(v: Any) -> str:
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    lines = []
    for name, table in tables.items():
        lines.append(f"[{name}]")
        lines += [f"{k} = {value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


@pytest.fixture
def write_config(tmp_path: Path) -> Callable[..., Path]:
    """Writes a tiny config (with section updates) to tmp_path and returns its path."""
    def write(name: str = "tiny.toml", **sections: Dict[str, Any]) -> Path:
        path = tmp_path / name
        path.write_text(toml_text(tiny_tables(**sections)))
        return path
    return write


@pytest.fixture(autouse=True)
def _repo_on_path(monkeypatch: pytest.MonkeyPatch) -> None:
    """The synthetic source is imported by name (``tests.train.synthetic``), also in subprocesses."""
    monkeypatch.syspath_prepend(str(REPO))
    old = os.environ.get("PYTHONPATH")
    monkeypatch.setenv("PYTHONPATH", str(REPO) + (os.pathsep + old if old else ""))
