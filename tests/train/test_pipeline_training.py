"""End to end on real pipeline data: data generate -> train -> export -> LM* with the result."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import lmstar

pytest.importorskip("torch")

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "train" / "cpu-tiny.toml"


@pytest.mark.slow
def test_a_tiny_run_on_pipeline_data_beats_the_majority_class_on_held_out_maps(tmp_path: Path, lmstar_cli) -> None:
    data, run, onnx = tmp_path / "expert", tmp_path / "run", tmp_path / "model.onnx"
    r = lmstar_cli("data", "generate", "--out", data, "--maps", 30, "--agents", "2:20", "--seed", 3,
                   "--no-time-limit", "--node-limit", 20000, "--workers", 1, "-q", timeout=600)
    assert r.code == 0, r.err
    r = lmstar_cli("train", "--config", CONFIG, "--out", run, "--no-progress", f"data.dir={data.as_posix()!r}",
                   "optim.epochs=1", "train.num_workers=0", timeout=600)
    assert r.code == 0, r.err
    epochs = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()
              if json.loads(line)["kind"] == "epoch"]
    last = epochs[-1]
    # Held-out maps only (split by map); the majority class is "wait" on the same samples.
    assert last["test_samples"] > 1000
    assert last["test_acc"] > last["majority_acc"] + 0.1, last
    r = lmstar_cli("export", run / "checkpoint.safetensors", "-o", onnx, timeout=600)
    assert r.code == 0, r.err
    # The trainer's held-out set and its phi_i baseline, recomputed by `lmstar accuracy` (same
    # split by map: the config's data.seed 0 and test_fraction 0.1, its defaults): the same
    # samples, the same phi_i agreement. (How the model compares with phi_i is a measurement,
    # docs/model-card.md, not a test.)
    r = lmstar_cli("accuracy", data, "--model", onnx, "--json", timeout=600)
    assert r.code == 0, r.err
    report = json.loads(r.out)
    assert report["samples"] == last["test_samples"]
    assert abs(report["phi"]["all"] - last["optimal_policy_acc"]) < 1e-9, (report["phi"], last)
    grid, starts, goals = lmstar.load_instance(lmstar.data_path("room-32-32-4.map"),
                                               lmstar.data_path("room-32-32-4-random-1.scen"), 8)
    res = lmstar.solve(grid, starts, goals, planner="odrmstar", inflation=1.1, policy="model", model=onnx)
    assert res.status == "solved" and res.predictions > 0
    assert lmstar.validate(grid, starts, goals, res.paths)["valid"]
