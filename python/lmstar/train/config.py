"""Training configuration: TOML files (``configs/train/<name>.toml``) parsed into dataclasses.

A config has four tables; every key is optional and defaults to the paper protocol
(docs/architecture.md, "The model, training and inference") where the protocol says something::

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

from .._config import check_value, config_error, read_table, setting
from .._config import read_toml as read_tables
from .._config import toml as _toml
from .presets import PRESETS, ModelConfig

__all__ = ["DataConfig", "OptimConfig", "RunConfig", "TrainConfig", "load_config", "parse_config"]

@dataclass
class DataConfig:
    """``[data]``: where the samples come from. ``source`` is ``module:function`` called as
    ``function(dir, test_fraction=..., seed=...) -> (train, test)``; ``dir`` is relative to the
    working directory. ``extra_dirs`` adds more data-set folders to ``dir``'s (a training mix:
    each folder is split by map on its own, and the source is then called with the list of
    folders). ``max_train_samples`` / ``max_test_samples`` use a random subset of that
    size, drawn with ``seed`` (0 = all samples). ``interacting_only`` and ``radius`` apply to
    models over the agent-centred observation (preset ``local``) only: train and evaluate on the
    samples with another agent within ``radius`` steps (see :class:`lmstar.dataset.samples.ExpertSamples`).
    ``label`` (local models only) is the training target: ``"expert"`` (the expert's move) or
    ``"lookahead"`` (a shortest move that stays clear of the other agents' expert paths for
    ``horizon`` steps; see :meth:`lmstar._lmstar.SampleBuilder.lookahead_targets`).
    ``table_cache`` (local models) is how many instances' distance tables each process keeps
    in memory (about 2 KB per agent on a 32 x 32 map, 8 KB on 64 x 64): samples are drawn across
    instances, so a cache smaller than the training set rebuilds tables on most draws."""

    dir: str = "data/expert"
    extra_dirs: List[str] = field(default_factory=list)
    test_fraction: float = setting(0.1, above=0.0, below=1.0)
    seed: int = setting(0, minimum=0)
    source: str = "lmstar.dataset:open_splits"
    max_train_samples: int = setting(0, minimum=0)
    max_test_samples: int = setting(0, minimum=0)
    interacting_only: bool = True
    radius: int = setting(2, minimum=0)
    label: str = setting("expert", choices=("expert", "lookahead"))
    horizon: int = setting(3, minimum=1)
    table_cache: int = setting(8192, minimum=1)


@dataclass
class OptimConfig:
    """``[optim]``: the paper protocol. ``batch_size`` is global (split over DDP processes);
    the learning rate is multiplied by ``lr_decay`` every ``lr_decay_every`` optimizer steps."""

    lr: float = setting(0.003, above=0.0)
    lr_decay: float = setting(0.992, above=0.0)
    lr_decay_every: int = setting(10_000, minimum=1)
    batch_size: int = setting(64, minimum=1)
    epochs: int = setting(10, minimum=1)
    weight_decay: float = setting(0.0, minimum=0.0)


@dataclass
class RunConfig:
    """``[train]``: seed, DataLoader workers, logging/checkpoint cadence in steps (0 = only at
    epoch ends), ``max_steps`` (stop early, 0 = never), device (``auto``, ``cpu``, ``cuda``),
    evaluation batch size and torch CPU threads (0 = torch's default)."""

    seed: int = setting(0, minimum=0)
    num_workers: int = setting(2, minimum=0)
    log_every: int = setting(100, minimum=0)
    checkpoint_every: int = setting(1000, minimum=0)
    max_steps: int = setting(0, minimum=0)
    device: str = setting("auto", choices=("auto", "cpu", "cuda"))
    eval_batch_size: int = setting(256, minimum=1)
    threads: int = setting(0, minimum=0)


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
#: ``[model]`` keys that follow from the preset's observation, not set in a config.
_DERIVED_MODEL_KEYS = ("in_channels", "num_actions", "input_size")


def _model_table(table: Any, source: str) -> Dict[str, Any]:
    """``[model]``: ``preset`` plus any :class:`ModelConfig` field; the result must be a valid
    model (checked here, so a bad config fails when it is read, not when training starts)."""
    model: Dict[str, Any] = {"preset": "paper"}
    if isinstance(table, Mapping) and "preset" in table:
        model["preset"] = check_value(table["preset"], str, "model.preset", source, {"choices": tuple(PRESETS)})
    overrides = read_table(ModelConfig, table, source, "model.", skip=("preset",))
    for key in _DERIVED_MODEL_KEYS:
        if key in overrides:
            raise config_error(source, f"model.{key}",
                               "follows from the preset's observation; choose the preset instead")
    try:
        dataclasses.replace(PRESETS[model["preset"]], **overrides)
    except InvalidInputError as e:
        raise config_error(source, "model", str(e)) from None
    model.update({k: list(v) if isinstance(v, tuple) else v for k, v in overrides.items()})
    return model


def parse_config(tables: Mapping[str, Any], source: str = "<config>") -> TrainConfig:
    """Builds a :class:`TrainConfig` from parsed TOML tables, checking every key, type and bound
    (:func:`lmstar._config.read_table`)."""
    cfg = TrainConfig(source=source)
    for name, table in tables.items():
        if name not in ("model", *_SECTIONS):
            raise config_error(source, name, "unknown table (expected [model], [data], [optim], [train])")
        if name == "model":
            cfg.model = _model_table(table, source)
            continue
        values = read_table(_SECTIONS[name], table, source, f"{name}.")
        setattr(cfg, name, dataclasses.replace(getattr(cfg, name), **values))
    if ":" not in cfg.data.source:
        raise config_error(source, "data.source", f"must be 'module:function', got {cfg.data.source!r}")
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
