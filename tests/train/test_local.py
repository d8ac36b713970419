"""The local preset end to end on the synthetic source: train, resume, export, run in the core
(NativeModel) and in ONNX Runtime with parity against torch; config and source checks."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

import lmstar  # noqa: E402
from lmstar import _lmstar  # noqa: E402
from lmstar.train.checkpoint import load_model  # noqa: E402
from lmstar.train.export import export_checkpoint  # noqa: E402
from lmstar.learned.onnx import OnnxModel  # noqa: E402
from lmstar.train.loop import train  # noqa: E402
from lmstar.train.config import load_config  # noqa: E402

LOCAL = {"model": {"preset": "local"}, "optim": {"epochs": 1}}


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory):
    """A local model trained (in two parts: stop at step 3, resume) and exported."""
    from .conftest import tiny_tables, toml_text

    folder = tmp_path_factory.mktemp("local")
    config = folder / "local.toml"
    config.write_text(toml_text(tiny_tables(**LOCAL)))
    torch.set_num_threads(1)
    first = train(load_config(config, ["train.max_steps=3"]), folder / "run", progress=False)
    assert first.step == 3 and not first.finished
    result = train(load_config(config), folder / "run", resume=True, progress=False)
    assert result.finished and result.step == 15  # 450 training samples / 32
    onnx_path = folder / "model.onnx"
    diff = export_checkpoint(result.checkpoint, onnx_path)
    assert diff <= 1e-4
    model, ckpt = load_model(result.checkpoint)
    assert ckpt.preset == "local" and ckpt.model_config.arch == "local-mlp"
    return model, onnx_path, result


def test_the_local_preset_trains_on_local_observations(trained) -> None:
    _, _, result = trained
    (rec,) = result.history
    assert rec["test_samples"] == 150 and 0.0 <= rec["test_acc"] <= 1.0
    # The synthetic labels are visible in channel 1; even 15 steps of an MLP do better than chance.
    assert rec["train_acc"] > 0.3


@pytest.mark.parametrize("batch", [1, 7, 300])
def test_exported_local_model_matches_torch_in_the_core_and_in_onnx_runtime(trained, batch: int) -> None:
    model, path, _ = trained
    obs = np.random.default_rng(batch).uniform(-1, 1, (batch, 8, 11, 11)).astype(np.float32)
    with torch.no_grad():
        expected = model(torch.from_numpy(obs)).numpy()
    native = _lmstar.NativeModel(str(path))
    assert Path(native.path) == path
    got = np.asarray(native.predict_logits(obs))
    assert got.shape == (batch, 5) and np.abs(got - expected).max() <= 1e-4
    onnx_model = OnnxModel(path, threads=1)
    assert onnx_model.observation == "local" and onnx_model.obs_shape == (8, 11, 11)
    assert np.abs(onnx_model.predict_logits(obs) - expected).max() <= 1e-4


def test_real_local_observations_run_in_both_runtimes(trained) -> None:
    model, path, _ = trained
    grid = np.ones((40, 45), dtype=bool)  # larger than the paper's 32 x 32
    grid[10, 5:20] = False
    positions = np.array([[0, 0], [0, 2], [20, 30], [39, 44]])
    goals = np.array([[39, 0], [5, 5], [21, 30], [0, 44]])
    obs = _lmstar.local_observations(grid, positions, goals)
    with torch.no_grad():
        expected = model(torch.from_numpy(obs)).numpy()
    assert np.abs(np.asarray(_lmstar.NativeModel(str(path)).predict_logits(obs)) - expected).max() <= 1e-4
    assert np.abs(OnnxModel(path).predict_logits(obs) - expected).max() <= 1e-4


def test_graph_interface_and_metadata_of_a_local_model(trained) -> None:
    import onnx

    model, path, _ = trained
    proto = onnx.load(str(path))
    (inp,) = proto.graph.input
    dims = inp.type.tensor_type.shape.dim
    assert inp.name == "obs" and dims[0].dim_param and [d.dim_value for d in dims[1:]] == [8, 11, 11]
    assert [o.name for o in proto.graph.output] == ["logits"]
    meta = OnnxModel(path).metadata
    assert meta["lmstar_preset"] == "local" and meta["lmstar_observation"] == "local"
    assert meta["lmstar_input"] == "obs float32 (B,8,11,11)"
    assert json.loads(meta["lmstar_model_config"]) == model.config.to_dict()


def test_a_local_model_rejects_paper_observations_and_vice_versa(trained, tmp_path: Path) -> None:
    _, path, _ = trained
    with pytest.raises(lmstar.InvalidInputError, match=r"shape \(B, 8, 11, 11\).*got \(2, 10, 32, 32\)"):
        OnnxModel(path).predict_logits(np.zeros((2, 10, 32, 32), np.float32))
    from lmstar.learned.policy import default_model_path

    paper = default_model_path().parent / "lmstar-cpu-tiny.onnx"
    assert OnnxModel(paper).observation == "paper"
    with pytest.raises(lmstar.InvalidInputError):
        _lmstar.NativeModel(str(paper))


def test_the_model_preset_selects_the_observation_of_the_source(write_config, tmp_path: Path) -> None:
    # A source hook without observation= cannot feed the local preset: one clear error, no files.
    config = write_config(model={"preset": "local"}, data={"source": "tests.train.synthetic:open_paper_splits"})
    with pytest.raises(lmstar.InvalidInputError, match="takes no observation= argument"):
        train(load_config(config), tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists()
    # A paper model on a local source (here: an MLP overridden to the paper input) is refused too.
    from lmstar.train.loop import check_observation
    from lmstar.train.model import PRESETS

    from .synthetic import SyntheticLocalSource

    with pytest.raises(lmstar.InvalidInputError, match=r"\(8, 11, 11\).*takes \(10, 32, 32\)"):
        check_observation(SyntheticLocalSource(4, 0), PRESETS["cpu-tiny"], "training")
    check_observation(SyntheticLocalSource(4, 0), PRESETS["local"], "training")

    class Declared(SyntheticLocalSource):
        observation = "paper"  # a source that names its kind is not sampled

    with pytest.raises(lmstar.InvalidInputError, match="have the 'paper' observation"):
        check_observation(Declared(4, 0), PRESETS["local"], "held-out")


def test_local_config_keys(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text('[model]\npreset = "local"\nmlp_hidden = [256, 64]\n[data]\ninteracting_only = false\nradius = 3\n')
    cfg = load_config(path)
    assert cfg.model == {"preset": "local", "mlp_hidden": [256, 64]}
    assert cfg.data.interacting_only is False and cfg.data.radius == 3
    for text, message in [('[data]\ninteracting_only = 1\n', "data.interacting_only: must be true or false"),
                          ('[data]\nradius = -1\n', "data.radius: must be >= 0"),
                          ('[model]\narch = 3\n', "model.arch: must be a string")]:
        path.write_text(text)
        with pytest.raises(lmstar.InvalidInputError, match=message):
            load_config(path)
