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
from lmstar.train.export import MIRRORS, average_mlps, export_checkpoints, load_onnx_metadata, mirrored_mlp  # noqa: E402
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


# Mirror averaging (lmstar export --mirror): action order wait, up, down, left, right.
_SWAP = {(True, False): [0, 2, 1, 3, 4], (False, True): [0, 1, 2, 4, 3], (True, True): [0, 2, 1, 4, 3]}


def _flip(obs: np.ndarray, rows: bool, cols: bool) -> np.ndarray:
    dims = tuple(d for d, on in ((-2, rows), (-1, cols)) if on)
    return np.ascontiguousarray(np.flip(obs, axis=dims))


@pytest.mark.parametrize("rows,cols", [(True, False), (False, True), (True, True)])
def test_a_mirrored_mlp_answers_for_the_mirror_image(rows: bool, cols: bool) -> None:
    model = _members()[0]
    copy = mirrored_mlp(model, rows=rows, cols=cols)
    obs = _obs(32, 4)
    with torch.no_grad():
        got = copy(torch.from_numpy(obs)).numpy()
        expected = model(torch.from_numpy(_flip(obs, rows, cols))).numpy()[:, _SWAP[(rows, cols)]]
        plain = model(torch.from_numpy(obs)).numpy()
    assert np.abs(got - expected).max() <= 1e-5 * (1 + np.abs(expected).max())
    assert np.abs(got - plain).max() > 1e-2  # a different function, not a copy
    assert sum(p.numel() for p in copy.parameters()) == sum(p.numel() for p in model.parameters())
    with pytest.raises(InvalidInputError, match="only local-mlp"):
        mirrored_mlp(create_model("cpu-tiny"), rows=rows, cols=cols)


def test_the_core_observes_a_mirrored_world_as_the_mirrored_observation() -> None:
    # On an open map no agent has two opposite shortest moves, so phi_j's tie order (channel 4)
    # cannot tell a world from its mirror image; the window reaches off the map on every side.
    free = np.ones((9, 13), bool)
    starts = [(0, 0), (2, 7), (4, 4), (8, 12), (6, 1), (3, 10)]
    goals = [(8, 3), (2, 9), (0, 12), (5, 5), (1, 1), (7, 8)]
    obs = _lmstar.local_observations(free, starts, goals)
    h, w = free.shape
    for rows, cols in _SWAP:
        def mirror(p):
            return (h - 1 - p[0] if rows else p[0], w - 1 - p[1] if cols else p[1])
        seen = _lmstar.local_observations(free, [mirror(p) for p in starts], [mirror(g) for g in goals])
        assert np.array_equal(seen, _flip(obs, rows, cols)), (rows, cols)


def test_a_mirror_averaged_export_treats_a_world_and_its_mirror_image_alike(tmp_path: Path, capsys) -> None:
    members = _members()[:2]
    paths = [str(save_checkpoint(tmp_path / f"m{k}.safetensors", preset="local", model_config=m.config,
                                 model_state=m.state_dict())) for k, m in enumerate(members)]
    out = tmp_path / "mirror.onnx"
    assert main(["export", *paths, "-o", str(out), "--mirror", "all"]) == 0
    assert "the mean of 2 checkpoints and their mirror images (all)" in capsys.readouterr().out
    model = _lmstar.NativeModel(str(out))
    assert model.native
    obs = _obs(16, 5)
    got = model.predict_logits(obs)
    copies = [mirrored_mlp(m, rows=r, cols=c) for m in members for r, c in MIRRORS["all"]]
    expected = _mean_logits(copies, obs)
    assert np.abs(got - expected).max() <= 1e-4 * (1 + np.abs(expected).max())
    for (rows, cols), swap in _SWAP.items():
        mirrored = model.predict_logits(_flip(obs, rows, cols))[:, swap]
        assert np.abs(mirrored - got).max() <= 1e-4 * (1 + np.abs(got).max())
    meta = load_onnx_metadata(out)
    assert meta is not None and meta["lmstar_mirror"] == "all" and json.loads(meta["lmstar_members"]) == paths
    assert json.loads(meta["lmstar_model_config"])["mlp_hidden"] == [4 * 256, 4 * 128]

    one = tmp_path / "lr.onnx"
    export_checkpoints(paths[:1], one, mirror="lr")
    lr = _lmstar.NativeModel(str(one)).predict_logits(obs)
    assert np.abs(lr - _mean_logits(copies[:2], obs)).max() <= 1e-4 * (1 + np.abs(lr).max())
    with pytest.raises(InvalidInputError, match="mirror 'quarter': expected one of none, lr, ud, all"):
        export_checkpoints(paths[:1], tmp_path / "bad.onnx", mirror="quarter")
    assert not (tmp_path / "bad.onnx").exists()
    paper = create_model("cpu-tiny")
    bad = save_checkpoint(tmp_path / "paper.safetensors", preset="cpu-tiny", model_config=paper.config,
                          model_state=paper.state_dict())
    with pytest.raises(InvalidInputError, match="paper.safetensors: architecture 'lmstar'; .* can be mirrored"):
        export_checkpoints([bad], tmp_path / "bad.onnx", mirror="lr")
    assert not (tmp_path / "bad.onnx").exists()
