"""Seed ensembles: several local checkpoints exported as one MLP whose logits are their mean."""

from __future__ import annotations

import json
from pathlib import Path
from typing import List

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

from lmstar import _lmstar  # noqa: E402
from lmstar._lmstar import InvalidInputError  # noqa: E402
from lmstar.cli import main  # noqa: E402
from lmstar.train.checkpoint import save_checkpoint  # noqa: E402
from lmstar.train.export import average_mlps, export_checkpoints, load_onnx_metadata  # noqa: E402
from lmstar.train.model import LmstarNet, create_model  # noqa: E402


def _members() -> List[LmstarNet]:
    """Three local models of other seeds, the third narrower (widths may differ)."""
    models = []
    for seed, hidden in ((0, (128, 64)), (1, (128, 64)), (2, (48, 24))):
        torch.manual_seed(seed)
        models.append(create_model("local", mlp_hidden=hidden).eval())
    return models


def _obs(batch: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)  # sparse, like the agent-centred observation
    return np.where(rng.random((batch, 8, 11, 11)) < 0.15, rng.uniform(-1, 1, (batch, 8, 11, 11)), 0).astype(np.float32)


def _mean_logits(models: List[LmstarNet], obs: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return (sum(m(torch.from_numpy(obs)) for m in models) / len(models)).numpy()


def test_the_averaged_mlp_gives_the_mean_of_the_members_logits() -> None:
    members = _members()
    merged = average_mlps(members)
    assert merged.config.arch == "local-mlp" and merged.config.mlp_hidden == (304, 152)
    obs = _obs(64, 0)
    with torch.no_grad():
        got = merged(torch.from_numpy(obs)).numpy()
    expected = _mean_logits(members, obs)
    assert np.abs(got - expected).max() <= 1e-5 * (1 + np.abs(expected).max())
    # Not any one member's logits: the mean differs from each.
    for m in members:
        assert np.abs(got - _mean_logits([m], obs)).max() > 1e-2


def test_exported_mean_runs_natively_in_the_core_with_its_members_listed(tmp_path: Path) -> None:
    members = _members()
    paths = [save_checkpoint(tmp_path / f"m{k}.safetensors", preset="local", model_config=m.config,
                             model_state=m.state_dict()) for k, m in enumerate(members)]
    out = tmp_path / "mean.onnx"
    assert export_checkpoints(paths, out) <= 1e-3
    model = _lmstar.NativeModel(str(out))
    assert model.native, "the averaged MLP should run on the native evaluator"
    obs = _obs(9, 1)
    expected = _mean_logits(members, obs)
    got = model.predict_logits(obs)
    assert got.shape == (9, 5) and np.abs(got - expected).max() <= 1e-4 * (1 + np.abs(expected).max())
    meta = load_onnx_metadata(out)
    assert meta is not None and meta["lmstar_preset"] == "local" and meta["lmstar_observation"] == "local"
    assert json.loads(meta["lmstar_members"]) == [str(p) for p in paths]
    assert json.loads(meta["lmstar_model_config"])["mlp_hidden"] == [304, 152]


def test_one_checkpoint_exports_as_before(tmp_path: Path) -> None:
    member = _members()[0]
    path = save_checkpoint(tmp_path / "m.safetensors", preset="local", model_config=member.config,
                           model_state=member.state_dict())
    export_checkpoints([path], tmp_path / "one.onnx")
    meta = load_onnx_metadata(tmp_path / "one.onnx")
    assert meta is not None and "lmstar_members" not in meta
    obs = _obs(4, 2)
    got = _lmstar.NativeModel(str(tmp_path / "one.onnx")).predict_logits(obs)
    assert np.abs(got - _mean_logits([member], obs)).max() <= 1e-4


def test_members_that_cannot_be_averaged_are_refused() -> None:
    local = _members()[0]
    with pytest.raises(InvalidInputError, match="model 2: architecture 'lmstar'; only local-mlp"):
        average_mlps([local, create_model("cpu-tiny")])
    with pytest.raises(InvalidInputError, match="model 2: .* 3 hidden layers differ from model 1's .* 2"):
        average_mlps([local, create_model("local", mlp_hidden=(32, 16, 8))])
    with pytest.raises(InvalidInputError, match="at least one model"):
        average_mlps([])


def test_the_cli_exports_the_mean_and_refuses_a_paper_member(tmp_path: Path, capsys) -> None:
    members = _members()[:2]
    paths = [str(save_checkpoint(tmp_path / f"m{k}.safetensors", preset="local", model_config=m.config,
                                 model_state=m.state_dict())) for k, m in enumerate(members)]
    out = tmp_path / "mean.onnx"
    assert main(["export", *paths, "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "the mean of 2 checkpoints" in text and "ONNX Runtime matches torch" in text
    obs = _obs(3, 3)
    assert np.abs(_lmstar.NativeModel(str(out)).predict_logits(obs) - _mean_logits(members, obs)).max() <= 1e-4

    paper = create_model("cpu-tiny")
    bad = save_checkpoint(tmp_path / "paper.safetensors", preset="cpu-tiny", model_config=paper.config,
                          model_state=paper.state_dict())
    try:
        code = main(["export", paths[0], str(bad), "-o", str(tmp_path / "bad.onnx")])
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("lmstar: error: ") and "only local-mlp" in err[0]
    assert f"{bad}: architecture 'lmstar'" in err[0]
    assert not (tmp_path / "bad.onnx").exists()
