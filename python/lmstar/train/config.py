"""Training configuration: TOML files (``configs/train/<name>.toml``) parsed into dataclasses.

A config has four tables; every key is optional and defaults to the paper protocol (docs/architecture.md, "The model, training and inference") where the protocol says something::

    [model]            # preset = "paper" | "cpu-small" | "cpu-tiny" | "local", plus ModelConfig fields
    preset = "paper"
    [data]             # the expert dataset (lmstar.dataset.samples.open_splits), split by map
    dir = "data/expert"
    test_fraction = 0.1
    seed = 0
    [optim]            # Adam, lr 0.003 x 0.992 every 10 k steps, batch 64, 10 epochs
    lr = 0.003
    [train]            # seed, workers, logging, checkpoints, device
    seed = 0

Unknown tables or keys and values of the wrong type raise :class:`lmstar.InvalidInputError`
naming the key and the file. Command-line overrides ``section.key=value`` take TOML values
(``optim.lr=0.001``, ``model.stage_blocks=[1,1,1]``); a value that is not TOML is a string.
This module needs no torch.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Sequence

from .._lmstar import InvalidInputError

from .._config import read_toml as read_tables
from .._config import toml as _toml

__all__ = ["DataConfig", "OptimConfig", "RunConfig", "TrainConfig", "load_config", "parse_config"]

#: ``[model]`` keys besides ``preset``: the fields of :class:`lmstar.train.model.ModelConfig` and their types.
MODEL_KEYS: Dict[str, type] = {
    "stem_channels": int, "stage_channels": list, "stage_blocks": list, "tokens": int, "token_width": int,
    "layers": int, "heads": int, "mlp_width": int, "head_width": int, "dropout": float,
    "arch": str, "mlp_hidden": list,
}


@dataclass
class DataConfig:
    """``[data]``: where the samples come from. ``source`` is ``module:function`` called as
    ``function(dir, test_fraction=..., seed=...) -> (train, test)``; ``dir`` is relative to the
    working directory. ``max_train_samples`` / ``max_test_samples`` use a random subset of that
    size, drawn with ``seed`` (0 = all samples). ``interacting_only`` and ``radius`` apply to
    models over the agent-centred observation (preset ``local``) only: train and evaluate on the
    samples with another agent within ``radius`` steps (see :class:`lmstar.dataset.samples.ExpertSamples`).
    ``label`` (local models only) is the training target: ``"expert"`` (the expert's move) or
    ``"lookahead"`` (a shortest move that stays clear of the other agents' expert paths for
    ``horizon`` steps; see :meth:`lmstar._lmstar.SampleBuilder.lookahead_targets`)."""

    dir: str = "data/expert"
    test_fraction: float = 0.1
    seed: int = 0
    source: str = "lmstar.dataset:open_splits"
    max_train_samples: int = 0
    max_test_samples: int = 0
    interacting_only: bool = True
    radius: int = 2
    label: str = "expert"
    horizon: int = 3


@dataclass
class OptimConfig:
    """``[optim]``: the paper protocol. ``batch_size`` is global (split over DDP processes);
    the learning rate is multiplied by ``lr_decay`` every ``lr_decay_every`` optimizer steps."""

    lr: float = 0.003
    lr_decay: float = 0.992
    lr_decay_every: int = 10_000
    batch_size: int = 64
    epochs: int = 10
    weight_decay: float = 0.0


@dataclass
class RunConfig:
    """``[train]``: seed, DataLoader workers, logging/checkpoint cadence in steps (0 = only at
    epoch ends), ``max_steps`` (stop early, 0 = never), device (``auto``, ``cpu``, ``cuda``),
    evaluation batch size and torch CPU threads (0 = torch's default)."""

    seed: int = 0
    num_workers: int = 2
    log_every: int = 100
    checkpoint_every: int = 1000
    max_steps: int = 0
    device: str = "auto"
    eval_batch_size: int = 256
    threads: int = 0


@dataclass
class TrainConfig:
    """A whole training config; ``model`` holds ``preset`` and any ModelConfig overrides."""

    model: Dict[str, Any] = field(default_factory=lambda: {"preset": "paper"})
    data: DataConfig = field(default_factory=DataConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    train: RunConfig = field(default_factory=RunConfig)
    source: str = "<defaults>"

    def to_dict(self) -> Dict[str, Any]:
        """The config as plain tables (what a checkpoint records)."""
        return {"model": dict(self.model), "data": dataclasses.asdict(self.data),
                "optim": dataclasses.asdict(self.optim), "train": dataclasses.asdict(self.train)}


_SECTIONS = {"data": DataConfig, "optim": OptimConfig, "train": RunConfig}
_POSITIVE = {"optim.lr", "optim.lr_decay", "optim.lr_decay_every", "optim.batch_size", "optim.epochs",
             "train.eval_batch_size"}
_NON_NEGATIVE = {"optim.weight_decay", "train.num_workers", "train.log_every", "train.checkpoint_every",
                 "train.max_steps", "train.threads", "data.max_train_samples", "data.max_test_samples", "data.seed", "train.seed", "data.radius",
                 "data.horizon"}


def _type_ok(value: Any, expected: type) -> bool:
    if expected is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if expected is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if expected is list:
        return isinstance(value, list) and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    return isinstance(value, expected)


def _type_name(expected: type) -> str:
    return {int: "an integer", float: "a number", str: "a string", list: "a list of integers",
            bool: "true or false"}[expected]


def parse_config(tables: Mapping[str, Any], source: str = "<config>") -> TrainConfig:
    """Builds a :class:`TrainConfig` from parsed TOML tables, checking every key and type."""
    def bad(key: str, why: str) -> InvalidInputError:
        return InvalidInputError(f"{source}: {key}: {why}")

    cfg = TrainConfig(source=source)
    for name, table in tables.items():
        if name not in ("model", *_SECTIONS):
            raise bad(name, "unknown table (expected [model], [data], [optim], [train])")
        if not isinstance(table, Mapping):
            raise bad(name, "must be a table")
        if name == "model":
            model: Dict[str, Any] = {"preset": "paper"}
            for key, value in table.items():
                expected = str if key == "preset" else MODEL_KEYS.get(key)
                if expected is None:
                    raise bad(f"model.{key}", "unknown key (expected preset or one of " + ", ".join(MODEL_KEYS) + ")")
                if not _type_ok(value, expected):
                    raise bad(f"model.{key}", f"must be {_type_name(expected)}, got {value!r}")
                model[key] = float(value) if expected is float else value
            cfg.model = model
            continue
        section = getattr(cfg, name)
        types = {f.name: type(f.default) for f in dataclasses.fields(section)}
        for key, value in table.items():
            full = f"{name}.{key}"
            if key not in types:
                raise bad(full, "unknown key (expected one of " + ", ".join(types) + ")")
            if not _type_ok(value, types[key]):
                raise bad(full, f"must be {_type_name(types[key])}, got {value!r}")
            if full in _POSITIVE and value <= 0:
                raise bad(full, f"must be > 0, got {value!r}")
            if full in _NON_NEGATIVE and value < 0:
                raise bad(full, f"must be >= 0, got {value!r}")
            setattr(section, key, float(value) if types[key] is float else value)
    if not 0.0 < cfg.data.test_fraction < 1.0:
        raise bad("data.test_fraction", f"must be in (0, 1), got {cfg.data.test_fraction!r}")
    if cfg.train.device not in ("auto", "cpu", "cuda"):
        raise bad("train.device", f"must be auto, cpu or cuda, got {cfg.train.device!r}")
    if cfg.data.label not in ("expert", "lookahead"):
        raise bad("data.label", f"must be expert or lookahead, got {cfg.data.label!r}")
    if cfg.data.horizon < 1:
        raise bad("data.horizon", f"must be >= 1, got {cfg.data.horizon!r}")
    if ":" not in cfg.data.source:
        raise bad("data.source", f"must be 'module:function', got {cfg.data.source!r}")
    return cfg


def _parse_value(text: str) -> Any:
    assert _toml is not None
    try:
        return _toml.loads(f"v = {text}")["v"]
    except _toml.TOMLDecodeError:
        return text


def apply_overrides(tables: Dict[str, Any], overrides: Sequence[str]) -> Dict[str, Any]:
    """Applies ``section.key=value`` overrides to parsed tables (a new dict is returned)."""
    out: Dict[str, Any] = {k: dict(v) if isinstance(v, Mapping) else v for k, v in tables.items()}
    for item in overrides:
        key, sep, value = item.partition("=")
        section, dot, name = key.strip().partition(".")
        if not sep or not dot or not section or not name:
            raise InvalidInputError(f"override {item!r}: expected section.key=value, e.g. optim.lr=0.001")
        table = out.setdefault(section, {})
        if not isinstance(table, dict):
            raise InvalidInputError(f"override {item!r}: {section} is not a table")
        table[name] = _parse_value(value.strip())
    return out


def load_config(path: "str | Path", overrides: Sequence[str] = ()) -> TrainConfig:
    """Reads ``path`` (TOML), applies the overrides and validates the result."""
    path = Path(path)
    tables = apply_overrides(read_tables(path), overrides)
    return parse_config(tables, source=str(path) + (" (with overrides)" if overrides else ""))


def config_from_dict(d: Mapping[str, Any], source: str) -> TrainConfig:
    """Rebuilds a config recorded by :meth:`TrainConfig.to_dict` (e.g. in a checkpoint)."""
    return parse_config(d, source=source)


def diff_keys(a: TrainConfig, b: TrainConfig) -> List[str]:
    """The ``section.key`` names whose values differ between two configs."""
    da, db = a.to_dict(), b.to_dict()
    keys = []
    for section in sorted(set(da) | set(db)):
        ta, tb = da.get(section, {}), db.get(section, {})
        keys += [f"{section}.{k}" for k in sorted(set(ta) | set(tb)) if ta.get(k) != tb.get(k)]
    return keys
