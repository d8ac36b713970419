"""Training checkpoints: one safetensors file holding weights, model config and training state.

Layout of ``checkpoint.safetensors`` (no pickle anywhere, so loading runs no code):

- tensors ``model/<name>``: the model's ``state_dict`` (weights and BatchNorm statistics);
- tensors ``optim/<param>/<key>``: the optimizer's per-parameter state (Adam moments, step);
- tensors ``rng/torch`` (and ``rng/cuda/<i>``): torch random-generator states;
- metadata ``format``, ``preset``, ``model_config`` (JSON of :class:`lmstar.train.model.ModelConfig`),
  ``optim_param_groups``, ``optim_scalars``, ``scheduler`` and ``train_state`` (JSON: step,
  epoch, position in the epoch, running counts, per-epoch metrics, config, numpy and Python
  random states).

Files are written atomically: to a temporary name in the same folder, flushed to disk, then
``os.replace``-d over the old checkpoint, so an interrupted write never leaves a broken file.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Optional, Tuple

import torch
from safetensors import safe_open
from safetensors.torch import save as _save_bytes

from .._lmstar import InvalidInputError
from .model import LmstarNet, ModelConfig

__all__ = ["FORMAT", "Checkpoint", "save_checkpoint", "read_checkpoint", "load_model", "write_atomic"]

#: The ``format`` metadata value of checkpoints written by this version.
FORMAT = "lmstar-checkpoint-1"


@dataclass
class Checkpoint:
    """A checkpoint read back: everything :func:`save_checkpoint` stored."""

    path: Path
    preset: str
    model_config: ModelConfig
    model_state: Dict[str, torch.Tensor]
    optimizer_state: Optional[Dict[str, Any]]
    scheduler_state: Optional[Dict[str, Any]]
    train_state: Dict[str, Any]
    rng: Dict[str, torch.Tensor]


def write_atomic(path: Path, data: bytes) -> None:
    """Writes ``data`` to ``path`` via a temporary file and ``os.replace``."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _optimizer_split(state: Dict[str, Any]) -> Tuple[Dict[str, torch.Tensor], Dict[str, Any]]:
    tensors: Dict[str, torch.Tensor] = {}
    scalars: Dict[str, Any] = {}
    for pid, per_param in state["state"].items():
        for key, value in per_param.items():
            if isinstance(value, torch.Tensor):
                tensors[f"optim/{pid}/{key}"] = value.detach().cpu().contiguous().clone()
            else:
                scalars[f"{pid}/{key}"] = value
    return tensors, scalars


def save_checkpoint(path: "str | Path", *, preset: str, model_config: ModelConfig,
                    model_state: Dict[str, torch.Tensor], optimizer_state: Optional[Dict[str, Any]] = None,
                    scheduler_state: Optional[Dict[str, Any]] = None,
                    train_state: Optional[Dict[str, Any]] = None,
                    rng: Optional[Dict[str, torch.Tensor]] = None) -> Path:
    """Writes a checkpoint atomically; returns its path. All JSON parts must be JSON-able."""
    path = Path(path)
    tensors = {f"model/{k}": v.detach().cpu().contiguous().clone() for k, v in model_state.items()}
    meta = {"format": FORMAT, "preset": preset, "model_config": model_config.to_json(),
            "train_state": json.dumps(train_state or {})}
    if optimizer_state is not None:
        opt_tensors, scalars = _optimizer_split(optimizer_state)
        tensors.update(opt_tensors)
        meta["optim_param_groups"] = json.dumps(optimizer_state["param_groups"])
        meta["optim_scalars"] = json.dumps(scalars)
    if scheduler_state is not None:
        meta["scheduler"] = json.dumps(scheduler_state)
    for key, value in (rng or {}).items():
        tensors[f"rng/{key}"] = value.detach().cpu().contiguous().clone()
    write_atomic(path, _save_bytes(tensors, metadata=meta))
    return path


def _json(meta: Dict[str, str], key: str, path: Path) -> Any:
    try:
        return json.loads(meta[key])
    except (KeyError, ValueError) as e:
        raise InvalidInputError(f"{path}: corrupt lmstar checkpoint (metadata {key!r}: {e})") from None


def read_checkpoint(path: "str | Path", *, weights_only: bool = False) -> Checkpoint:
    """Reads a checkpoint. A missing, truncated or foreign file raises
    :class:`lmstar.InvalidInputError` naming the file."""
    path = Path(path)
    if not path.is_file():
        raise InvalidInputError(f"{path}: no such checkpoint file")
    tensors: Dict[str, torch.Tensor] = {}
    try:
        with safe_open(str(path), framework="pt") as f:
            meta: Dict[str, str] = f.metadata() or {}
            for key in f.keys():
                if weights_only and not key.startswith("model/"):
                    continue
                tensors[key] = f.get_tensor(key)
    except Exception as e:  # safetensors raises its own error types for every kind of damage
        raise InvalidInputError(f"{path}: not a readable lmstar checkpoint ({type(e).__name__}: {e})") from None
    if meta.get("format") != FORMAT:
        raise InvalidInputError(f"{path}: not an lmstar checkpoint (format {meta.get('format')!r}, "
                                f"expected {FORMAT!r})")
    try:
        config = ModelConfig.from_json(meta["model_config"])
    except (KeyError, ValueError, TypeError) as e:
        raise InvalidInputError(f"{path}: corrupt lmstar checkpoint (model_config: {e})") from None
    model_state = {k[len("model/"):]: v for k, v in tensors.items() if k.startswith("model/")}
    optimizer_state = scheduler_state = None
    if not weights_only and "optim_param_groups" in meta:
        state: Dict[int, Dict[str, Any]] = {}
        for key, value in tensors.items():
            if key.startswith("optim/"):
                _, pid, name = key.split("/", 2)
                state.setdefault(int(pid), {})[name] = value
        for key, value in _json(meta, "optim_scalars", path).items():
            pid, name = key.split("/", 1)
            state.setdefault(int(pid), {})[name] = value
        optimizer_state = {"state": state, "param_groups": _json(meta, "optim_param_groups", path)}
    if not weights_only and "scheduler" in meta:
        scheduler_state = _json(meta, "scheduler", path)
    rng = {k[len("rng/"):]: v for k, v in tensors.items() if k.startswith("rng/")}
    return Checkpoint(path=path, preset=meta.get("preset", ""), model_config=config, model_state=model_state,
                      optimizer_state=optimizer_state, scheduler_state=scheduler_state,
                      train_state=_json(meta, "train_state", path), rng=rng)


def load_model(path: "str | Path") -> Tuple[LmstarNet, Checkpoint]:
    """Rebuilds the model stored in a checkpoint (in eval mode) from its own config."""
    ckpt = read_checkpoint(path, weights_only=True)
    model = LmstarNet(ckpt.model_config)
    try:
        model.load_state_dict(ckpt.model_state, strict=True)
    except RuntimeError as e:
        first = str(e).strip().splitlines()
        raise InvalidInputError(f"{ckpt.path}: weights do not match the stored model config "
                                f"({first[1].strip() if len(first) > 1 else first[0]})") from None
    return model.eval(), ckpt
