"""Training (docs/architecture.md, "The model, training and inference"): cross-entropy, Adam,
batch 64, lr 0.003 x 0.992 every 10 k steps.

Run it with ``lmstar train --config configs/train/<name>.toml [--resume] [--out DIR]``, or on
several GPUs / nodes with ``torchrun --nproc_per_node=K -m lmstar train ...`` (one process per
device, DistributedDataParallel, gloo on CPU and NCCL on CUDA). The output folder holds:

- ``checkpoint.safetensors``: weights, model config and the whole training state (see
  :mod:`lmstar.train.checkpoint`), written atomically at every ``checkpoint_every`` steps and at the
  end of every epoch; ``--resume`` continues from it, giving exactly the run that was not
  interrupted (same batches, same updates);
- ``metrics.jsonl``: one JSON record per ``log_every`` steps (``kind = "step"``) and per epoch
  (``kind = "epoch"``: train accuracy, held-out accuracy, the optimal individual policy's and
  the majority class's accuracy on the same held-out samples);
- ``curves.png``: loss and accuracy curves.

The data are any pair of :class:`SampleSource` (the expert dataset by default, through
``[data] source``); a batch is one ``source.batch(indices)`` call, made in DataLoader workers.
The model preset selects the observation: the ``local`` preset (agent-centred ``8 x 11 x 11``)
trains on the local observation of the interacting samples (``[data] interacting_only``,
``radius``), the others on the paper's ``10 x 32 x 32``.
"""

from __future__ import annotations

import importlib
import inspect
import os
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import numpy as np
import torch
import torch.distributed as dist
from torch import nn

from .._lmstar import InvalidInputError
from .checkpoint import read_checkpoint, save_checkpoint
from .state import EpochCounts, RunState
from .model import LmstarNet, ModelConfig, PRESETS
from .data import EpochBatches, SampleSource, SubsetSource, evaluate, make_loader, shard_batches
from .config import DataConfig, TrainConfig, diff_keys
from .metrics import MetricsLog, plot_curves

__all__ = ["SampleSource", "open_data", "check_observation", "model_config_of", "train", "check_resumable",
           "TrainResult", "CHECKPOINT_NAME"]

CHECKPOINT_NAME = "checkpoint.safetensors"


def open_data(data: DataConfig, observation: str = "paper") -> Tuple[SampleSource, SampleSource]:
    """The hook behind ``[data]``: imports ``data.source`` (``module:function``, by default
    ``lmstar.dataset:open_splits``) and returns its ``(train, test)`` split.

    ``observation`` is the model's (:attr:`lmstar.train.model.ModelConfig.observation`). For
    ``"local"`` the source is called with ``observation="local"``, ``interacting_only`` and
    ``radius`` from ``[data]`` as well, so it must accept them; a paper-observation source is
    called as before."""
    module_name, _, func_name = data.source.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as e:
        raise InvalidInputError(f"data.source: cannot import {module_name!r} ({e})") from None
    func = getattr(module, func_name, None)
    if func is None:
        raise InvalidInputError(f"data.source: {module_name!r} has no function {func_name!r}")
    extra: Dict[str, Any] = {}
    if observation != "paper":
        extra = {"observation": observation, "interacting_only": data.interacting_only, "radius": data.radius}
        if data.label != "expert":
            extra.update(label=data.label, horizon=data.horizon)
        try:
            params = inspect.signature(func).parameters
        except (TypeError, ValueError):
            params = {}  # type: ignore[assignment]
        takes_any = any(v.kind is inspect.Parameter.VAR_KEYWORD for v in params.values())
        if not takes_any and not all(k in params for k in extra):
            raise InvalidInputError(f"data.source: {data.source} takes no observation= argument, but the model "
                                    f"needs the {observation!r} observation")
        if takes_any or "cache" in params:  # optional: a source of its own may not cache tables
            extra["cache"] = data.table_cache
    dirs: Any = [data.dir, *data.extra_dirs] if data.extra_dirs else data.dir
    train_src, test_src = func(dirs, test_fraction=data.test_fraction, seed=data.seed, **extra)
    if data.max_train_samples and data.max_train_samples < len(train_src):
        train_src = SubsetSource(train_src, data.max_train_samples, data.seed)
    if data.max_test_samples and data.max_test_samples < len(test_src):
        test_src = SubsetSource(test_src, data.max_test_samples, data.seed + 1)
    if len(train_src) == 0 or len(test_src) == 0:
        raise InvalidInputError(f"{', '.join([data.dir, *data.extra_dirs])}: empty split ({len(train_src)} training, "
                                f"{len(test_src)} held-out samples)")
    return train_src, test_src


def check_observation(source: SampleSource, mcfg: ModelConfig, what: str) -> None:
    """Raises :class:`lmstar.InvalidInputError` unless ``source``'s observations have the
    model's input shape. A source that names its kind (``observation = "paper" | "local"``, as
    :class:`lmstar.dataset.samples.ExpertSamples` does) is taken at its word; of any other, one sample
    is built."""
    inner: Any = source.source if isinstance(source, SubsetSource) else source
    declared = getattr(inner, "observation", None)
    if isinstance(declared, str):
        if declared != mcfg.observation:
            raise InvalidInputError(f"data.source: the {what} samples have the {declared!r} observation, the model "
                                    f"takes the {mcfg.observation!r} one {mcfg.input_shape}")
        return
    obs = np.asarray(source.batch(np.zeros(1, dtype=np.int64))[0])
    if tuple(obs.shape[1:]) != mcfg.input_shape:
        raise InvalidInputError(f"data.source: the {what} observations are {tuple(obs.shape[1:])}, the model "
                                f"({mcfg.observation} observation) takes {mcfg.input_shape}")


def model_config_of(cfg: TrainConfig) -> Tuple[str, ModelConfig]:
    """The preset name and the :class:`ModelConfig` that ``[model]`` describes."""
    fields = dict(cfg.model)
    preset = fields.pop("preset", "paper")
    if preset not in PRESETS:
        raise InvalidInputError(f"{cfg.source}: model.preset: unknown preset {preset!r} (choose one of "
                                f"{', '.join(PRESETS)})")
    base = PRESETS[preset].to_dict()
    base.update(fields)
    try:
        return preset, ModelConfig.from_dict(base)
    except InvalidInputError as e:
        raise InvalidInputError(f"{cfg.source}: [model]: {e}") from None


@dataclass
class TrainResult:
    """What :func:`train` returns: the final step and epoch, whether every epoch ran, the
    per-epoch metrics, and the checkpoint path."""

    step: int
    epoch: int
    finished: bool
    history: List[Dict[str, Any]]
    checkpoint: Path


class _Dist:
    """The process group: world size, rank and sum-reduction (a no-op in one process)."""

    def __init__(self, device: torch.device) -> None:
        self.world = int(os.environ.get("WORLD_SIZE", "1"))
        self.rank = int(os.environ.get("RANK", "0"))
        self.local_rank = int(os.environ.get("LOCAL_RANK", "0"))
        self.owned = False
        if self.world > 1 and not dist.is_initialized():
            dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
            self.owned = True

    def sum(self, values: List[float]) -> List[float]:
        if self.world == 1:
            return values
        t = torch.tensor(values, dtype=torch.float64)
        dist.all_reduce(t)
        return [float(v) for v in t.tolist()]

    def barrier(self) -> None:
        if self.world > 1:
            dist.barrier()

    def close(self) -> None:
        if self.owned:
            dist.destroy_process_group()


def _device(name: str) -> torch.device:
    if name == "cuda" or (name == "auto" and torch.cuda.is_available()):
        if not torch.cuda.is_available():
            raise InvalidInputError("train.device: cuda requested but no CUDA device is available")
        return torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
    return torch.device("cpu")


def _rng_state() -> Tuple[Dict[str, torch.Tensor], Dict[str, Any]]:
    tensors = {"torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        for i, s in enumerate(torch.cuda.get_rng_state_all()):
            tensors[f"cuda/{i}"] = s
    np_state: Any = np.random.get_state()
    py_state = random.getstate()
    extra = {"numpy": [np_state[0], np_state[1].tolist(), *np_state[2:]],
             "python": [py_state[0], list(py_state[1]), py_state[2]]}
    return tensors, extra


def _set_rng_state(tensors: Dict[str, torch.Tensor], extra: Dict[str, Any]) -> None:
    if "torch" in tensors:
        torch.set_rng_state(tensors["torch"])
    cuda = [tensors[f"cuda/{i}"] for i in range(torch.cuda.device_count()) if f"cuda/{i}" in tensors]
    if cuda and len(cuda) == torch.cuda.device_count():
        torch.cuda.set_rng_state_all(cuda)
    if "numpy" in extra:
        n = extra["numpy"]
        state: Any = (n[0], np.asarray(n[1], dtype=np.uint32), *n[2:])  # numpy's legacy 5-tuple
        np.random.set_state(state)
    if "python" in extra:
        p = extra["python"]
        random.setstate((p[0], tuple(p[1]), p[2]))


def _save(path: Path, preset: str, mcfg: ModelConfig, model: nn.Module, opt: torch.optim.Optimizer,
          sched: Any, state: RunState, running: EpochCounts, cfg: TrainConfig) -> None:
    tensors, extra = _rng_state()
    train_state = {**state.to_dict(), "running": running.to_list(), "config": cfg.to_dict(), "rng": extra}
    save_checkpoint(path, preset=preset, model_config=mcfg, model_state=model.state_dict(),
                    optimizer_state=opt.state_dict(), scheduler_state=sched.state_dict(),
                    train_state=train_state, rng=tensors)


def _epoch_record(epoch: int, step: int, lr: float, tr: EpochCounts, ev: List[float], majority: int) -> Dict[str, Any]:
    """``ev`` is :func:`lmstar.train.data.evaluate`'s ``[samples, correct, loss sum, optimal
    correct, majority correct]``."""
    return {"kind": "epoch", "epoch": epoch, "step": step, "lr": lr,
            "train_samples": int(tr.samples), "train_acc": tr.correct / tr.samples,
            "train_loss": tr.loss_sum / tr.samples, "train_optimal_policy_acc": tr.optimal_correct / tr.samples,
            "test_samples": int(ev[0]), "test_acc": ev[1] / ev[0], "test_loss": ev[2] / ev[0],
            "optimal_policy_acc": ev[3] / ev[0], "majority_acc": ev[4] / ev[0], "majority_class": majority}


def train(cfg: TrainConfig, out: "str | Path", *, resume: bool = False, progress: bool = True) -> TrainResult:
    """Runs (or, with ``resume``, continues) the training that ``cfg`` describes, writing the
    checkpoint, ``metrics.jsonl`` and ``curves.png`` into ``out``. Under torchrun every process
    calls this; rank 0 writes the files."""
    out = Path(out)
    device = _device(cfg.train.device)
    group = _Dist(device)
    try:
        return _run(cfg, out, resume, progress, device, group)
    finally:
        group.close()


def _run(cfg: TrainConfig, out: Path, resume: bool, progress: bool, device: torch.device,
         group: _Dist) -> TrainResult:
    from tqdm import tqdm

    if cfg.train.threads:
        torch.set_num_threads(cfg.train.threads)
    if device.type == "cuda":
        torch.cuda.set_device(device)
    preset, mcfg = model_config_of(cfg)
    if cfg.optim.batch_size % group.world:
        raise InvalidInputError(f"{cfg.source}: optim.batch_size {cfg.optim.batch_size} is not divisible by the "
                                f"{group.world} processes")
    per_rank = cfg.optim.batch_size // group.world
    rank0 = group.rank == 0
    # Before creating anything: bad data leaves no trace.
    train_src, test_src = open_data(cfg.data, mcfg.observation)
    check_observation(train_src, mcfg, "training")
    check_observation(test_src, mcfg, "held-out")
    if rank0:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise InvalidInputError(f"cannot create {out}: {e.strerror or e}") from None
    group.barrier()
    ckpt_path = check_resumable(cfg, out, resume)
    seed = cfg.train.seed
    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)
    random.seed(seed)
    model = LmstarNet(mcfg).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.optim.lr, weight_decay=cfg.optim.weight_decay)
    sched = torch.optim.lr_scheduler.StepLR(opt, step_size=cfg.optim.lr_decay_every, gamma=cfg.optim.lr_decay)
    state = RunState()
    running = EpochCounts()
    log = MetricsLog(out / "metrics.jsonl", enabled=rank0)
    if ckpt_path is not None:
        ck = read_checkpoint(ckpt_path)
        model.load_state_dict(ck.model_state)
        if ck.optimizer_state is None or ck.scheduler_state is None:
            raise InvalidInputError(f"{ckpt_path}: holds weights only, no training state to resume")
        opt.load_state_dict(ck.optimizer_state)
        sched.load_state_dict(ck.scheduler_state)
        ts = ck.train_state
        state = RunState.from_dict(ts)
        if rank0:  # the stored counts are summed over processes; the others start from zero
            running = EpochCounts.from_list(ts["running"])
        _set_rng_state(ck.rng, ts["rng"])
        log.truncate_after(state.step)
    else:
        log.reset()
    net: nn.Module = model
    if group.world > 1:
        net = nn.parallel.DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None)
    autocast = device.type == "cuda" and torch.cuda.is_bf16_supported()
    ckpt_file = out / CHECKPOINT_NAME
    c = cfg.train

    def checkpoint() -> None:
        total = EpochCounts.from_list(group.sum(running.to_list()))
        if rank0:
            _save(ckpt_file, preset, mcfg, model, opt, sched, state, total, cfg)
        group.barrier()

    stopped = False
    net.train()
    batches = EpochBatches(len(train_src), per_rank, rank=group.rank, world=group.world, seed=seed,
                           epoch=state.epoch, skip=state.batch_in_epoch)
    loader = make_loader(train_src, batches, c.num_workers, seed, device)
    test_loader = make_loader(test_src, shard_batches(len(test_src), c.eval_batch_size, rank=group.rank,
                                                      world=group.world), c.num_workers, seed, device)
    while state.epoch < cfg.optim.epochs and not stopped:
        epoch = state.epoch
        batches.set_epoch(epoch, state.batch_in_epoch)
        bar = tqdm(loader, total=len(batches) + state.batch_in_epoch, initial=state.batch_in_epoch,
                   desc=f"epoch {epoch + 1}/{cfg.optim.epochs}", unit="batch", disable=not (progress and rank0),
                   dynamic_ncols=True, leave=False)
        for obs, expert, optimal in bar:
            obs_d, expert_d = obs.to(device, non_blocking=True), expert.to(device, non_blocking=True)
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=autocast):
                logits = net(obs_d)
            loss = nn.functional.cross_entropy(logits.float(), expert_d)
            opt.zero_grad(set_to_none=True)
            loss.backward()  # type: ignore[no-untyped-call]
            opt.step()
            sched.step()
            state.step += 1
            state.batch_in_epoch += 1
            loss_v = loss.detach().item()
            running.add(len(expert), float((logits.argmax(1) == expert_d).sum()), loss_v,
                        float((optimal == expert).sum()), np.bincount(expert.numpy(), minlength=5))
            state.window_loss += loss_v
            state.window_steps += 1
            step = state.step
            if c.log_every and step % c.log_every == 0:
                rec = {"kind": "step", "step": step, "epoch": epoch, "loss": state.window_loss / state.window_steps,
                       "lr": sched.get_last_lr()[0], "train_acc": running.correct / running.samples}
                log.write(rec)
                bar.set_postfix(loss=f"{rec['loss']:.3f}", acc=f"{rec['train_acc']:.3f}")
                state.window_loss, state.window_steps = 0.0, 0
            if c.max_steps and step >= c.max_steps:
                stopped = True
                break
            if c.checkpoint_every and step % c.checkpoint_every == 0:
                checkpoint()
        bar.close()
        if stopped:
            break
        tr = EpochCounts.from_list(group.sum(running.to_list()))
        majority = int(np.argmax(tr.labels))
        ev = group.sum(evaluate(net, test_loader, device=device, majority=majority, autocast=autocast))
        rec = _epoch_record(epoch + 1, state.step, float(sched.get_last_lr()[0]), tr, ev, majority)
        state.history.append(rec)
        log.write(rec)
        state.epoch, state.batch_in_epoch = epoch + 1, 0
        running = EpochCounts()
        checkpoint()
        if rank0:
            plot_curves(log.records(), out / "curves.png", title=f"lmstar {preset}")
            if progress:
                tqdm.write(f"epoch {epoch + 1}/{cfg.optim.epochs}: train acc {rec['train_acc']:.4f}, held-out acc "
                           f"{rec['test_acc']:.4f} (optimal policy {rec['optimal_policy_acc']:.4f}, majority class "
                           f"{rec['majority_acc']:.4f}), held-out loss {rec['test_loss']:.4f}")
    if stopped:
        checkpoint()
    return TrainResult(step=state.step, epoch=state.epoch, finished=state.epoch >= cfg.optim.epochs,
                       history=list(state.history), checkpoint=ckpt_file)


def check_resumable(cfg: TrainConfig, out: Path, resume: bool) -> Optional[Path]:
    """The checkpoint to resume from (or None), refusing to silently overwrite or mismatch."""
    path = out / CHECKPOINT_NAME
    if resume:
        if not path.is_file():
            raise InvalidInputError(f"{out}: nothing to resume (no {CHECKPOINT_NAME})")
        ckpt = read_checkpoint(path, weights_only=True)
        recorded = ckpt.train_state.get("config", {})
        if recorded:
            from .config import config_from_dict
            differs = [k for k in diff_keys(config_from_dict(recorded, str(path)), cfg)
                       if not k.startswith("train.") or k in ("train.seed",)]
            if differs:
                raise InvalidInputError(f"{path}: the checkpoint was trained with different settings "
                                        f"({', '.join(differs)}); resume with the same config or choose another --out")
        return path
    if path.exists():
        raise InvalidInputError(f"{out} already holds {CHECKPOINT_NAME}; pass --resume to continue it or choose "
                                "another --out")
    return None

