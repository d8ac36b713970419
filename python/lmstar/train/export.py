"""ONNX export of a trained model: ``lmstar export CHECKPOINT -o model.onnx``.

The exported graph takes ``obs`` float32 ``(B, C, S, S)`` -- the model config's input: ``(B, 10,
32, 32)`` for the paper's observation, ``(B, 8, 11, 11)`` for the agent-centred one (preset
``local``) -- and returns ``logits`` float32 ``(B, 5)`` (actions ``0 wait, 1 up, 2 down, 3 left,
4 right``), with a dynamic batch axis. Its ``metadata_props`` record the format, the preset name,
the model config (JSON), the observation kind and the action order, so
:class:`lmstar.learned.onnx.OnnxModel` can describe what it loaded. Planning runs the file
through ONNX Runtime and needs no torch; exporting needs the ``train`` extra.
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path
from typing import Any, Dict, Optional

import numpy as np
import torch

from .._lmstar import InvalidInputError, LmstarError
from .checkpoint import load_model, write_atomic
from .model import LmstarNet

__all__ = ["ONNX_FORMAT", "DEFAULT_OPSET", "export_model", "export_checkpoint", "onnx_metadata"]

#: The ``lmstar_format`` metadata value of exported policies.
ONNX_FORMAT = "lmstar-policy-1"
DEFAULT_OPSET = 17


def onnx_metadata(model: LmstarNet, preset: str) -> Dict[str, str]:
    """The ``metadata_props`` written into an exported file."""
    c = model.config
    return {"lmstar_format": ONNX_FORMAT, "lmstar_preset": preset, "lmstar_model_config": c.to_json(),
            "lmstar_actions": "wait,up,down,left,right", "lmstar_observation": c.observation,
            "lmstar_input": f"obs float32 {_shape_text(model)}",
            "lmstar_output": f"logits float32 (B,{c.num_actions})"}


def _shape_text(model: LmstarNet) -> str:
    c = model.config
    return f"(B,{c.in_channels},{c.input_size},{c.input_size})"


def export_model(model: LmstarNet, output: "str | Path", *, preset: str = "", opset: int = DEFAULT_OPSET,
                 verify: bool = True) -> float:
    """Exports ``model`` to ``output`` (written atomically). With ``verify``, runs the file in
    ONNX Runtime on random observations at batch 1 and 7 and returns the largest absolute logit
    difference from torch (raising if it exceeds 1e-4 of the largest logit's magnitude, at least
    1e-4: a trained model's logits on random observations reach the hundreds, where float32
    steps are about 1e-4); otherwise returns 0.0."""
    import onnx

    if opset < 17:
        raise InvalidInputError(f"opset {opset}: lmstar exports need opset >= 17")
    output = Path(output)
    model = model.eval()
    c = model.config
    example = torch.zeros(2, c.in_channels, c.input_size, c.input_size)
    buffer = io.BytesIO()
    fastpath = torch.backends.mha.get_fastpath_enabled()
    torch.backends.mha.set_fastpath_enabled(False)  # the fused encoder kernel has no ONNX form
    try:
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation and tracer notes
            target: Any = buffer  # the exporter accepts a binary file object
            torch.onnx.export(model, (example,), target, input_names=["obs"], output_names=["logits"],
                              dynamic_axes={"obs": {0: "batch"}, "logits": {0: "batch"}},
                              opset_version=opset, do_constant_folding=True, dynamo=False)
    finally:
        torch.backends.mha.set_fastpath_enabled(fastpath)
    proto = onnx.load_from_string(buffer.getvalue())
    for key, value in onnx_metadata(model, preset).items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    proto.doc_string = f"lmstar next-action policy: obs {_shape_text(model)} -> logits (B,{c.num_actions})"
    onnx.checker.check_model(proto)
    data = proto.SerializeToString()
    diff = _verify(model, data) if verify else 0.0
    try:
        write_atomic(output, data)
    except OSError as e:
        raise InvalidInputError(f"cannot write {output}: {e.strerror or e}") from None
    return diff


def _verify(model: LmstarNet, data: bytes, tolerance: float = 1e-4) -> float:
    import onnxruntime as ort

    session = ort.InferenceSession(data, providers=["CPUExecutionProvider"])
    c = model.config
    rng = np.random.default_rng(0)
    worst, scale = 0.0, 1.0
    for batch in (1, 7):
        obs = (rng.random((batch, c.in_channels, c.input_size, c.input_size)) < 0.2).astype(np.float32)
        with torch.no_grad():
            expected = model(torch.from_numpy(obs)).numpy()
        got = session.run(["logits"], {"obs": obs})[0]
        worst = max(worst, float(np.abs(got - expected).max()))
        scale = max(scale, float(np.abs(expected).max()))
    if not worst <= tolerance * scale:
        raise LmstarError(f"ONNX export differs from torch by {worst:.2e} (> {tolerance:g} x the largest logit "
                          f"magnitude {scale:.3g})")
    return worst


def export_checkpoint(checkpoint: "str | Path", output: "str | Path", *, opset: int = DEFAULT_OPSET,
                      verify: bool = True) -> float:
    """Exports the model of a training checkpoint (see :func:`export_model`)."""
    model, ckpt = load_model(checkpoint)
    return export_model(model, output, preset=ckpt.preset, opset=opset, verify=verify)


def load_onnx_metadata(path: "str | Path") -> Optional[Dict[str, str]]:
    """The ``metadata_props`` of an ONNX file (None when it cannot be read)."""
    import onnx

    try:
        proto = onnx.load(str(path), load_external_data=False)
    except Exception:
        return None
    return {p.key: p.value for p in proto.metadata_props}
