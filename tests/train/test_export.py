"""ONNX export and the torch-free inference wrapper: parity, metadata, input checks."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

import lmstar  # noqa: E402
from lmstar.train.checkpoint import save_checkpoint  # noqa: E402
from lmstar.train.export import export_checkpoint, export_model  # noqa: E402
from lmstar.learned.onnx import OnnxModel  # noqa: E402
from lmstar.train.model import create_model  # noqa: E402


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory):
    """A cpu-small model with non-trivial BatchNorm statistics, saved and exported."""
    torch.manual_seed(5)
    torch.set_num_threads(1)
    model = create_model("cpu-small")
    model.train()
    with torch.no_grad():  # a few forward passes move the BatchNorm running statistics off their defaults
        for _ in range(3):
            model((torch.rand(16, 10, 32, 32) < 0.3).float())
    model.eval()
    folder = tmp_path_factory.mktemp("export")
    ckpt = save_checkpoint(folder / "checkpoint.safetensors", preset="cpu-small", model_config=model.config,
                           model_state=model.state_dict())
    onnx_path = folder / "model.onnx"
    diff = export_checkpoint(ckpt, onnx_path)
    assert diff <= 1e-4
    return model, onnx_path


@pytest.mark.parametrize("batch", [1, 5, 64])
def test_onnx_runtime_matches_torch(exported, batch: int) -> None:
    model, path = exported
    obs = (np.random.default_rng(batch).random((batch, 10, 32, 32)) < 0.25).astype(np.float32)
    with torch.no_grad():
        expected = model(torch.from_numpy(obs)).numpy()
    got = OnnxModel(path, threads=1).predict_logits(obs)
    assert got.shape == (batch, 5) and got.dtype == np.float32
    assert np.abs(got - expected).max() <= 1e-4
    assert (OnnxModel(path).predict_actions(obs) == expected.argmax(1)).all()


def test_graph_interface_and_metadata(exported) -> None:
    import onnx

    model, path = exported
    proto = onnx.load(str(path))
    assert proto.opset_import[0].version >= 17
    (inp,) = proto.graph.input
    assert inp.name == "obs" and inp.type.tensor_type.elem_type == onnx.TensorProto.FLOAT
    dims = inp.type.tensor_type.shape.dim
    assert dims[0].dim_param and [d.dim_value for d in dims[1:]] == [10, 32, 32]
    assert [o.name for o in proto.graph.output] == ["logits"]
    m = OnnxModel(path)
    assert m.preset == "cpu-small" and m.config == model.config.to_dict()
    assert m.metadata["lmstar_actions"] == "wait,up,down,left,right"


def test_bad_inputs_are_clear_errors(exported, tmp_path: Path) -> None:
    _, path = exported
    m = OnnxModel(path)
    with pytest.raises(lmstar.InvalidInputError, match="obs must be float32, got float64"):
        m.predict_logits(np.zeros((1, 10, 32, 32)))
    with pytest.raises(lmstar.InvalidInputError, match=r"shape \(B, 10, 32, 32\).*got \(10, 32, 32\)"):
        m.predict_logits(np.zeros((10, 32, 32), np.float32))
    with pytest.raises(lmstar.InvalidInputError, match=r"got \(2, 9, 32, 32\)"):
        m.predict_logits(np.zeros((2, 9, 32, 32), np.float32))
    with pytest.raises(lmstar.InvalidInputError, match="numpy array"):
        m.predict_logits([[0.0]])  # type: ignore[arg-type]
    with pytest.raises(lmstar.InvalidInputError, match="no such model file"):
        OnnxModel(tmp_path / "missing.onnx")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a model")
    with pytest.raises(lmstar.InvalidInputError, match=f"{junk}: not a loadable ONNX model"):
        OnnxModel(junk)
    with pytest.raises(lmstar.InvalidInputError, match="opset 13"):
        export_model(create_model("cpu-tiny"), tmp_path / "x.onnx", opset=13)


def test_inference_imports_no_torch(exported) -> None:
    model, path = exported
    obs = (np.random.default_rng(9).random((3, 10, 32, 32)) < 0.25).astype(np.float32)
    with torch.no_grad():
        expected = model(torch.from_numpy(obs)).numpy()
    np.save(path.with_name("obs.npy"), obs)
    code = textwrap.dedent(f"""
        import sys
        sys.modules["torch"] = None  # any 'import torch' now raises ImportError
        import numpy as np
        import lmstar
        from lmstar.learned.onnx import OnnxModel
        logits = OnnxModel({str(path)!r}, threads=1).predict_logits(np.load({str(path.with_name('obs.npy'))!r}))
        assert sys.modules["torch"] is None
        np.save({str(path.with_name('out.npy'))!r}, logits)
    """)
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
    got = np.load(path.with_name("out.npy"))
    assert np.abs(got - expected).max() <= 1e-4


def test_the_parity_check_is_relative_to_the_logits_and_catches_a_wrong_graph(tmp_path: Path) -> None:
    """Trained models reach logits in the hundreds on the check's random observations, where
    float32 steps are about 1e-4: the check allows 1e-4 of the largest logit, and still fails for
    a graph that is not the model's."""
    from lmstar.train.export import _verify

    torch.manual_seed(0)
    big = create_model("local")
    with torch.no_grad():
        for p in big.parameters():
            p.mul_(20.0)
    path = tmp_path / "big.onnx"
    diff = export_model(big, path, preset="local")
    obs = (np.random.default_rng(0).random((7, 8, 11, 11)) < 0.2).astype(np.float32)
    with torch.no_grad():
        scale = float(np.abs(big(torch.from_numpy(obs)).numpy()).max())
    assert scale > 100 and diff <= 1e-4 * scale
    other = create_model("local")
    with pytest.raises(lmstar.LmstarError, match="differs from torch"):
        _verify(other, path.read_bytes())
