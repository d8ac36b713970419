"""Training configs: the shipped TOML files, strict keys and types, overrides."""

from __future__ import annotations

from pathlib import Path

import pytest

import lmstar
from lmstar.train.config import load_config, parse_config

from .conftest import REPO

CONFIGS = sorted((REPO / "configs" / "train").glob("*.toml"))


def test_shipped_configs_parse_and_paper_is_the_protocol() -> None:
    names = {p.stem for p in CONFIGS}
    assert {"paper", "cpu-small", "cpu-tiny"} <= names
    for path in CONFIGS:
        load_config(path)
    cfg = load_config(REPO / "configs" / "train" / "paper.toml")
    o = cfg.optim
    assert (o.lr, o.lr_decay, o.lr_decay_every, o.batch_size, o.epochs) == (0.003, 0.992, 10_000, 64, 10)
    assert cfg.model == {"preset": "paper"}
    assert cfg.data.source == "lmstar.dataset:open_splits"


@pytest.mark.parametrize("text, message", [
    ("[optim]\nlearning_rate = 0.1\n", "optim.learning_rate: unknown key"),
    ("[optim]\nlr = \"fast\"\n", "optim.lr: must be a number"),
    ("[optim]\nbatch_size = 6.5\n", "optim.batch_size: must be an integer"),
    ("[optim]\nepochs = true\n", "optim.epochs: must be an integer"),
    ("[optim]\nbatch_size = 0\n", "optim.batch_size: must be >= 1"),
    ("[trian]\nseed = 1\n", "trian: unknown table"),
    ("[model]\nlayers = \"2\"\n", "model.layers: must be an integer"),
    ("[model]\nwidth = 2\n", "model.width: unknown key"),
    ("[model]\nstage_blocks = [1, \"a\"]\n", "model.stage_blocks: must be an array of integers"),
    ("[data]\ntest_fraction = 1.5\n", "data.test_fraction: must be < 1"),
    ("[train]\ndevice = \"tpu\"\n", "train.device: must be one of auto, cpu, cuda"),
    ("optim = 3\n", "optim: must be a table"),
    ("[optim\n", "not valid TOML"),
])
def test_bad_configs_name_the_key_and_the_file(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(lmstar.InvalidInputError) as info:
        load_config(path)
    assert message in str(info.value)
    assert str(path) in str(info.value)


def test_missing_config_file(tmp_path: Path) -> None:
    with pytest.raises(lmstar.InvalidInputError, match="cannot read the config"):
        load_config(tmp_path / "none.toml")


def test_overrides_take_toml_values(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text("[optim]\nlr = 0.1\n")
    cfg = load_config(path, ["optim.lr=0.5", "model.stage_blocks=[1, 2, 1]", "data.dir=/some/where", "train.seed=4"])
    assert cfg.optim.lr == 0.5 and cfg.train.seed == 4 and cfg.data.dir == "/some/where"
    assert cfg.model["stage_blocks"] == [1, 2, 1]
    assert isinstance(cfg.optim.lr, float)
    with pytest.raises(lmstar.InvalidInputError, match="expected section.key=value"):
        load_config(path, ["lr=0.5"])
    with pytest.raises(lmstar.InvalidInputError, match="optim.epochs: must be an integer"):
        load_config(path, ["optim.epochs=ten"])


def test_defaults_are_the_paper_protocol() -> None:
    cfg = parse_config({})
    assert (cfg.optim.lr, cfg.optim.batch_size, cfg.optim.epochs) == (0.003, 64, 10)
    assert cfg.model["preset"] == "paper"
