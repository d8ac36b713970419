"""DistributedDataParallel through torchrun: two gloo processes on the CPU."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("torch")

from lmstar.train.checkpoint import read_checkpoint  # noqa: E402


@pytest.mark.slow
def test_torchrun_two_processes(write_config, tmp_path: Path) -> None:
    config = write_config(optim={"epochs": 2, "batch_size": 32}, train={"num_workers": 0, "threads": 1})
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
           "-m", "lmstar", "train", "--config", str(config), "--out", str(out), "--no-progress"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=None)
    assert proc.returncode == 0, proc.stderr[-3000:]
    # Only rank 0 reports and writes; the epoch covered every sample once across the two processes.
    assert proc.stdout.count("finished 2 epochs") == 1, proc.stdout
    ckpt = read_checkpoint(out / "checkpoint.safetensors")
    assert ckpt.train_state["epoch"] == 2
    *_, epoch = [r for r in map(json.loads, (out / "metrics.jsonl").read_text().splitlines()) if r["kind"] == "epoch"]
    assert epoch["train_samples"] == 450 and epoch["test_samples"] == 150
    assert epoch["step"] == 30  # 225 samples per process and epoch, in batches of 16
    assert epoch["test_acc"] > epoch["majority_acc"]
    assert not list(out.glob(".*tmp*"))
