"""The training loop: it learns, reports the baselines, checkpoints, and resumes exactly."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import lmstar  # noqa: E402
from lmstar.train.checkpoint import load_model, read_checkpoint  # noqa: E402
from lmstar.train.loop import CHECKPOINT_NAME, train  # noqa: E402
from lmstar.train.config import parse_config  # noqa: E402
from lmstar.train.data import EpochBatches  # noqa: E402
from torch.utils.data import DistributedSampler  # noqa: E402

from .conftest import tiny_tables  # noqa: E402
from .synthetic import SyntheticSource  # noqa: E402


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    torch.set_num_threads(1)


def test_a_tiny_run_learns_and_reports_every_epoch(tmp_path: Path) -> None:
    result = train(parse_config(tiny_tables(optim={"epochs": 2})), tmp_path, progress=False)
    assert result.finished and result.epoch == 2 and result.step == 2 * 15  # 450 samples / 32 -> 15 batches
    last = result.history[-1]
    for key in ("train_acc", "test_acc", "optimal_policy_acc", "majority_acc", "test_loss", "train_loss"):
        assert 0.0 <= last[key] <= (1.0 if key.endswith("acc") else 10.0), key
    assert last["test_samples"] == 150 and last["majority_class"] == 0
    # It beats both baselines on the held-out samples.
    assert last["test_acc"] > last["majority_acc"] + 0.2
    assert last["test_acc"] > last["optimal_policy_acc"]
    records = [json.loads(x) for x in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in records if r["kind"] == "epoch"] == [1, 2]
    assert [r["step"] for r in records if r["kind"] == "step"] == list(range(4, 31, 4))
    png = (tmp_path / "curves.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    ckpt = read_checkpoint(tmp_path / CHECKPOINT_NAME)
    assert ckpt.preset == "cpu-tiny" and ckpt.train_state["step"] == 30 and ckpt.train_state["epoch"] == 2
    assert ckpt.train_state["history"] == result.history
    model, _ = load_model(tmp_path / CHECKPOINT_NAME)
    obs, expert, _ = SyntheticSource(150, 4).batch(np.arange(150))
    with torch.no_grad():
        acc = float((model(torch.from_numpy(obs)).argmax(1).numpy() == expert).mean())
    assert acc == pytest.approx(last["test_acc"])


def test_resumed_run_equals_uninterrupted(tmp_path: Path) -> None:
    tables = tiny_tables(optim={"epochs": 2, "lr_decay_every": 7, "lr_decay": 0.5},
                         train={"checkpoint_every": 5})
    full = train(parse_config(tables), tmp_path / "full", progress=False)
    # Interrupted mid-epoch 1 (after step 22, past the checkpoint at step 20), then resumed.
    cut = tiny_tables(optim={"epochs": 2, "lr_decay_every": 7, "lr_decay": 0.5},
                      train={"checkpoint_every": 5, "max_steps": 22})
    part = train(parse_config(cut), tmp_path / "cut", progress=False)
    assert not part.finished and part.step == 22 and part.epoch == 1
    resumed = train(parse_config(tables), tmp_path / "cut", resume=True, progress=False)
    assert resumed.finished and resumed.step == full.step
    a = read_checkpoint(tmp_path / "full" / CHECKPOINT_NAME)
    b = read_checkpoint(tmp_path / "cut" / CHECKPOINT_NAME)
    assert a.model_state.keys() == b.model_state.keys()
    for k in a.model_state:
        assert torch.equal(a.model_state[k], b.model_state[k]), k
    assert a.scheduler_state == b.scheduler_state
    assert resumed.history == full.history
    assert (tmp_path / "full" / "metrics.jsonl").read_text() == (tmp_path / "cut" / "metrics.jsonl").read_text()


def test_refuses_to_overwrite_or_to_resume_nothing(tmp_path: Path) -> None:
    cfg = parse_config(tiny_tables(train={"max_steps": 1}))
    with pytest.raises(lmstar.InvalidInputError, match="nothing to resume"):
        train(cfg, tmp_path, resume=True, progress=False)
    train(cfg, tmp_path, progress=False)
    with pytest.raises(lmstar.InvalidInputError, match="already holds checkpoint.safetensors"):
        train(cfg, tmp_path, progress=False)
    other = parse_config(tiny_tables(optim={"lr": 0.01}))
    with pytest.raises(lmstar.InvalidInputError, match=r"different settings \(optim.lr\)"):
        train(other, tmp_path, resume=True, progress=False)


@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty"])
def test_corrupt_checkpoint_names_the_file(tmp_path: Path, damage: str) -> None:
    train(parse_config(tiny_tables(train={"max_steps": 1})), tmp_path, progress=False)
    path = tmp_path / CHECKPOINT_NAME
    data = path.read_bytes()
    path.write_bytes({"truncate": data[: len(data) // 2], "garbage": b"\x07" * 100, "empty": b""}[damage])
    with pytest.raises(lmstar.InvalidInputError, match="not a readable lmstar checkpoint") as info:
        read_checkpoint(path)
    assert str(path) in str(info.value)
    with pytest.raises(lmstar.InvalidInputError, match=str(path)):
        train(parse_config(tiny_tables()), tmp_path, resume=True, progress=False)


def test_dataloader_workers_give_the_same_run(tmp_path: Path) -> None:
    # Two epochs: the (persistent) workers switch epochs and serve the held-out batches too.
    base = tiny_tables(optim={"epochs": 2})
    with_workers = tiny_tables(optim={"epochs": 2}, train={"num_workers": 2})
    ra = train(parse_config(base), tmp_path / "a", progress=False)
    rb = train(parse_config(with_workers), tmp_path / "b", progress=False)
    a = read_checkpoint(tmp_path / "a" / CHECKPOINT_NAME).model_state
    b = read_checkpoint(tmp_path / "b" / CHECKPOINT_NAME).model_state
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert ra.history == rb.history


def test_epoch_batches_shard_and_skip() -> None:
    full = EpochBatches(10, 3, rank=0, world=1, seed=1, epoch=0).batches
    assert sorted(i for b in full for i in b) == list(range(10)) and [len(b) for b in full] == [3, 3, 3, 1]
    assert EpochBatches(10, 3, rank=0, world=1, seed=1, epoch=0, skip=2).batches == full[2:]
    assert EpochBatches(10, 3, rank=0, world=1, seed=1, epoch=1).batches != full
    r0 = EpochBatches(10, 3, rank=0, world=2, seed=1, epoch=0).batches
    r1 = EpochBatches(10, 3, rank=1, world=2, seed=1, epoch=0).batches
    assert sorted(i for b in r0 + r1 for i in b) == list(range(10))
    assert [len(b) for b in r0] == [len(b) for b in r1]
    assert len(EpochBatches(10, 3, rank=0, world=1, seed=1, epoch=0, skip=2)) == 2
    # Same order as torch's DistributedSampler, also with padding (11 samples over 2 processes).
    for world in (1, 2, 3):
        for rank in range(world):
            sampler = DistributedSampler(range(11), num_replicas=world, rank=rank, shuffle=True, seed=4)  # type: ignore[arg-type]
            sampler.set_epoch(2)
            ours = EpochBatches(11, 100, rank=rank, world=world, seed=4, epoch=2).batches
            assert ours == [list(sampler)]


def test_missing_data_module_is_a_clear_error(tmp_path: Path) -> None:
    cfg = parse_config(tiny_tables(data={"source": "lmstar.no_such_module:open_splits"}))
    with pytest.raises(lmstar.InvalidInputError, match="data.source: cannot import 'lmstar.no_such_module'"):
        train(cfg, tmp_path, progress=False)


def test_sample_caps_use_random_subsets(tmp_path: Path) -> None:
    cfg = parse_config(tiny_tables(optim={"epochs": 1}, data={"max_train_samples": 200, "max_test_samples": 50}))
    (rec,) = train(cfg, tmp_path, progress=False).history
    assert rec["train_samples"] == 200 and rec["test_samples"] == 50 and rec["step"] == 7
