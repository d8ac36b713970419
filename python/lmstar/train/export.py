"""ONNX export of a trained model: ``lmstar export CHECKPOINT -o model.onnx``.

The exported graph takes ``obs`` float32 ``(B, C, S, S)`` -- the model config's input: ``(B, 10,
32, 32)`` for the paper's observation, ``(B, 8, 11, 11)`` for the agent-centred one (preset
``local``) -- and returns ``logits`` float32 ``(B, 5)`` (actions ``0 wait, 1 up, 2 down, 3 left,
4 right``), with a dynamic batch axis. Its ``metadata_props`` record the format, the preset name,
the model config (JSON), the observation kind and the action order, so
:class:`lmstar.learned.onnx.OnnxModel` can describe what it loaded. Planning runs the file
through ONNX Runtime and needs no torch; exporting needs the ``train`` extra.

``lmstar export A B C -o model.onnx`` (several checkpoints of the ``local`` preset, e.g. the same
training with other seeds) writes one MLP whose logits are the mean of theirs
(:func:`average_mlps`): still a plain MLP, so it runs on the core's native evaluator, at a cost
per observation that grows with the members' total width (docs/model-card.md, "The seeds' mean").
``--mirror`` adds each checkpoint's mirror images to that mean (:func:`mirrored_mlp`,
docs/model-card.md, "Mirror averaging").
"""

from __future__ import annotations

import dataclasses
import io
import json
import warnings
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
import torch

from .._lmstar import InvalidInputError, LmstarError
from .checkpoint import load_model, write_atomic
from .model import LmstarNet

__all__ = ["ONNX_FORMAT", "DEFAULT_OPSET", "export_model", "export_checkpoint", "export_checkpoints", "average_mlps",
           "mirrored_mlp", "MIRRORS", "onnx_metadata"]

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
                 verify: bool = True, metadata: Optional[Mapping[str, str]] = None) -> float:
    """Exports ``model`` to ``output`` (written atomically), with :func:`onnx_metadata` and any
    further ``metadata`` entries. With ``verify``, runs the file in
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
    for key, value in {**onnx_metadata(model, preset), **(metadata or {})}.items():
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


def average_mlps(models: Sequence[LmstarNet], names: Optional[Sequence[str]] = None) -> LmstarNet:
    """One ``local-mlp`` network whose logits are the mean of ``models``' logits.

    The members' hidden units sit side by side: the first layer stacks their weights, every
    further hidden layer is block-diagonal (member k's units read only member k's), and the output
    layer concatenates theirs divided by K. The result equals the mean up to float rounding and is
    a plain MLP (widths the sums of the members'), so the core evaluates it natively. The members
    need the ``local-mlp`` architecture, the same input and output and the same number of hidden
    layers; their widths may differ. Errors name a member by ``names[k]`` (default ``model k+1``).
    """
    if not models:
        raise InvalidInputError("averaging needs at least one model")
    label = list(names) if names is not None else [f"model {k + 1}" for k in range(len(models))]
    first = models[0].config
    for k, m in enumerate(models):
        c = m.config
        if c.arch != "local-mlp":
            raise InvalidInputError(f"{label[k]}: architecture {c.arch!r}; only local-mlp models (the local "
                                    f"preset) can be averaged into one MLP")
        if (c.in_channels, c.input_size, c.num_actions, len(c.mlp_hidden)) != (
                first.in_channels, first.input_size, first.num_actions, len(first.mlp_hidden)):
            raise InvalidInputError(f"{label[k]}: input ({c.in_channels},{c.input_size},{c.input_size}), "
                                    f"{c.num_actions} actions and {len(c.mlp_hidden)} hidden layers differ from "
                                    f"{label[0]}'s ({first.in_channels},{first.input_size},{first.input_size}), "
                                    f"{first.num_actions} and {len(first.mlp_hidden)}")
    widths = tuple(sum(m.config.mlp_hidden[i] for m in models) for i in range(len(first.mlp_hidden)))
    merged = LmstarNet(dataclasses.replace(first, mlp_hidden=widths)).eval()
    targets = _linears(merged)
    n = len(models)
    with torch.no_grad():
        for layer in targets:
            layer.weight.zero_()
            layer.bias.zero_()
        row = [0] * len(targets)  # where each layer's block of the current member starts (its outputs)
        for m in models:
            sources = _linears(m)
            for i, (src, dst) in enumerate(zip(sources, targets)):
                n_out, n_in = src.weight.shape
                col = 0 if i == 0 else row[i - 1]  # the previous layer's block of this member
                if i == len(targets) - 1:
                    dst.weight[:, col:col + n_in] = src.weight / n
                    dst.bias.add_(src.bias / n)
                else:
                    dst.weight[row[i]:row[i] + n_out, col:col + n_in] = src.weight
                    dst.bias[row[i]:row[i] + n_out] = src.bias
            for i, src in enumerate(sources[:-1]):
                row[i] += src.weight.shape[0]
    return merged


#: The mirror sets of ``lmstar export --mirror``: which reflections of the observation, as (flip
#: rows, flip columns), join the mean. Each keeps vertical moves vertical and horizontal moves
#: horizontal, so the experts' tie order (vertical shortest moves before horizontal ones) holds in
#: every copy; a quarter turn would reverse it (docs/model-card.md, "Mirror averaging").
MIRRORS: Dict[str, Tuple[Tuple[bool, bool], ...]] = {
    "none": ((False, False),),
    "lr": ((False, False), (False, True)),
    "ud": ((False, False), (True, False)),
    "all": ((False, False), (False, True), (True, False), (True, True)),
}

# Action order wait, up, down, left, right: flipping rows swaps up and down, columns left and right.
_ROW_FLIP_ACTIONS = [0, 2, 1, 3, 4]
_COL_FLIP_ACTIONS = [0, 1, 2, 4, 3]


def mirrored_mlp(model: LmstarNet, *, rows: bool, cols: bool, name: str = "") -> LmstarNet:
    """A copy of the ``local-mlp`` ``model`` that answers for the mirror image of what it sees.

    Its logits on an observation are ``model``'s logits on that observation flipped (``rows``:
    top to bottom, ``cols``: left to right), with the flipped moves swapped back (up and down,
    left and right). Flipping is a permutation of the input that is its own inverse, so the
    first layer's weight rows are flipped the same way and the output rows swapped; the copy is
    exact and has ``model``'s size. Raises :class:`InvalidInputError` for other architectures,
    naming the model by ``name`` where given.
    """
    c = model.config
    if c.arch != "local-mlp" or c.num_actions != len(_ROW_FLIP_ACTIONS):
        raise InvalidInputError(f"{name + ': ' if name else ''}architecture {c.arch!r}; only local-mlp models "
                                f"(the local preset) with 5 actions can be mirrored ({c.num_actions} here)")
    copy = LmstarNet(c).eval()
    copy.load_state_dict(model.state_dict())
    layers = _linears(copy)
    dims = [d for d, on in ((-2, rows), (-1, cols)) if on]
    actions = list(range(c.num_actions))
    if rows:
        actions = [actions[a] for a in _ROW_FLIP_ACTIONS]
    if cols:
        actions = [actions[a] for a in _COL_FLIP_ACTIONS]
    with torch.no_grad():
        first, last = layers[0], layers[-1]
        if dims:
            shaped = first.weight.reshape(-1, c.in_channels, c.input_size, c.input_size)
            first.weight.copy_(torch.flip(shaped, dims=dims).reshape(first.weight.shape))
        last.weight.copy_(last.weight[actions].clone())
        last.bias.copy_(last.bias[actions].clone())
    return copy


def _linears(model: LmstarNet) -> List[torch.nn.Linear]:
    return [layer for layer in model.mlp if isinstance(layer, torch.nn.Linear)]


def export_checkpoints(checkpoints: Sequence["str | Path"], output: "str | Path", *, mirror: str = "none",
                       opset: int = DEFAULT_OPSET, verify: bool = True) -> float:
    """Exports one checkpoint (:func:`export_checkpoint`) or the mean of several local-preset
    checkpoints as one MLP (:func:`average_mlps`). ``mirror`` (a key of :data:`MIRRORS`) adds each
    checkpoint's mirrored copies (:func:`mirrored_mlp`) to the mean. The file's metadata lists the
    members (``lmstar_members``, JSON, as given) and the mirror set (``lmstar_mirror``) when not
    ``none``; its preset is theirs when they share one."""
    if mirror not in MIRRORS:
        raise InvalidInputError(f"mirror {mirror!r}: expected one of {', '.join(MIRRORS)}")
    if len(checkpoints) == 1 and mirror == "none":
        return export_checkpoint(checkpoints[0], output, opset=opset, verify=verify)
    loaded = [load_model(c) for c in checkpoints]
    presets = {ckpt.preset for _, ckpt in loaded}
    names = [str(c) for c in checkpoints]
    models, labels = [], []
    for (model, _), name in zip(loaded, names):
        for rows, cols in MIRRORS[mirror]:
            models.append(mirrored_mlp(model, rows=rows, cols=cols, name=name) if rows or cols else model)
            labels.append(name)
    merged = average_mlps(models, names=labels)
    metadata = {"lmstar_members": json.dumps(names)}
    if mirror != "none":
        metadata["lmstar_mirror"] = mirror
    return export_model(merged, output, preset=presets.pop() if len(presets) == 1 else "", opset=opset,
                        verify=verify, metadata=metadata)


def load_onnx_metadata(path: "str | Path") -> Optional[Dict[str, str]]:
    """The ``metadata_props`` of an ONNX file (None when it cannot be read)."""
    import onnx

    try:
        proto = onnx.load(str(path), load_external_data=False)
    except Exception:
        return None
    return {p.key: p.value for p in proto.metadata_props}
