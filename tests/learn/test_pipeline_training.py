"""End to end on real pipeline data: data generate -> train -> export -> LM* with the result."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import lmstar

pytest.importorskip("torch")

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "train" / "cpu-tiny.toml"


def lmstar_cli(*args: object) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lmstar", *map(str, args)], capture_output=True, text=True,
                          timeout=600)


def test_a_tiny_run_on_pipeline_data_beats_the_majority_class_on_held_out_maps(tmp_path: Path) -> None:
    data, run, onnx = tmp_path / "expert", tmp_path / "run", tmp_path / "model.onnx"
    r = lmstar_cli("data", "generate", "--out", data, "--maps", 30, "--agents", "2:20", "--seed", 3,
                   "--no-time-limit", "--node-limit", 20000, "--workers", 1, "-q")
    assert r.returncode == 0, r.stderr
    r = lmstar_cli("train", "--config", CONFIG, "--out", run, "--no-progress", f"data.dir={data.as_posix()!r}",
                   "optim.epochs=1", "data.max_test_samples=3000", "train.num_workers=0")
    assert r.returncode == 0, r.stderr
    epochs = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()
              if json.loads(line)["kind"] == "epoch"]
    last = epochs[-1]
    # Held-out maps only (split by map); the majority class is "wait" on the same samples.
    assert last["test_samples"] > 1000
    assert last["test_acc"] > last["majority_acc"] + 0.1, last
    # The phi_i baseline is reported beside it (a measurement, docs/model-card.md, not a test).
    assert 0.0 < last["optimal_policy_acc"] <= 1.0
    r = lmstar_cli("export", run / "checkpoint.safetensors", "-o", onnx)
    assert r.returncode == 0, r.stderr
    grid, starts, goals = lmstar.load_instance(lmstar.data_path("room-32-32-4.map"),
                                               lmstar.data_path("room-32-32-4-random-1.scen"), 8)
    res = lmstar.solve(grid, starts, goals, planner="odrmstar", inflation=1.1, policy="model", model=onnx)
    assert res.status == "solved" and res.predictions > 0
    assert lmstar.validate(grid, starts, goals, res.paths)["valid"]
