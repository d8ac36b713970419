"""Running an exported model with ONNX Runtime only (no torch): what LM* calls while planning.

    >>> from lmstar.inference import OnnxModel
    >>> model = OnnxModel("model.onnx", threads=1)        # doctest: +SKIP
    >>> logits = model.predict_logits(obs)                 # obs: float32 (B, 10, 32, 32)  # doctest: +SKIP

Actions are ``0 wait, 1 up, 2 down, 3 left, 4 right``. This module imports numpy and
onnxruntime, never torch, so planning works without the ``train`` extra.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict, Optional, Sequence

import numpy as np

from ._lmstar import InvalidInputError

__all__ = ["OnnxModel", "OBS_SHAPE", "NUM_ACTIONS"]

#: Shape of one observation (SPEC section 4) and the number of actions.
OBS_SHAPE = (10, 32, 32)
NUM_ACTIONS = 5


class OnnxModel:
    """An exported lmstar policy (``lmstar export``) in an ONNX Runtime session.

    ``threads`` sets ONNX Runtime's intra-op threads (None: its default, all cores; 1 is the
    fastest per call when several searches run in parallel). ``providers`` defaults to the CPU.
    A missing or invalid file, or a graph that is not ``obs (B,10,32,32) -> logits (B,5)``,
    raises :class:`lmstar.InvalidInputError` naming the file.
    """

    def __init__(self, path: "str | Path", threads: Optional[int] = None,
                 providers: Optional[Sequence[str]] = None) -> None:
        import onnxruntime as ort

        self.path = Path(path)
        if not self.path.is_file():
            raise InvalidInputError(f"{self.path}: no such model file")
        if threads is not None and threads < 1:
            raise InvalidInputError(f"threads must be >= 1, got {threads}")
        options = ort.SessionOptions()
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        if threads is not None:
            options.intra_op_num_threads = threads
            options.inter_op_num_threads = 1
            if threads > 1:
                # Idle worker threads sleep instead of spinning, so that between model calls
                # they do not take the core the search runs on.
                options.add_session_config_entry("session.intra_op.allow_spinning", "0")
        try:
            self._session = ort.InferenceSession(str(self.path), sess_options=options,
                                                 providers=list(providers or ["CPUExecutionProvider"]))
        except Exception as e:  # onnxruntime raises its own exception types for unreadable graphs
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise InvalidInputError(f"{self.path}: not a loadable ONNX model ({first})") from None
        inputs, outputs = self._session.get_inputs(), self._session.get_outputs()
        if [i.name for i in inputs] != ["obs"] or "logits" not in [o.name for o in outputs]:
            raise InvalidInputError(f"{self.path}: expected one input 'obs' and an output 'logits', found inputs "
                                    f"{[i.name for i in inputs]} and outputs {[o.name for o in outputs]}")
        if list(inputs[0].shape[1:]) != list(OBS_SHAPE) or inputs[0].type != "tensor(float)":
            raise InvalidInputError(f"{self.path}: input 'obs' is {inputs[0].type} {inputs[0].shape}, "
                                    f"expected float32 (B, {', '.join(map(str, OBS_SHAPE))})")
        self.metadata: Dict[str, str] = dict(self._session.get_modelmeta().custom_metadata_map)

    @property
    def preset(self) -> str:
        """The preset name recorded at export ("" if unknown)."""
        return self.metadata.get("lmstar_preset", "")

    @property
    def config(self) -> Dict[str, Any]:
        """The model config recorded at export (empty if unknown)."""
        text = self.metadata.get("lmstar_model_config")
        return dict(json.loads(text)) if text else {}

    def predict_logits(self, obs: np.ndarray) -> np.ndarray:
        """Logits ``(B, 5)`` float32 for observations ``obs`` float32 ``(B, 10, 32, 32)``, B >= 1."""
        if not isinstance(obs, np.ndarray):
            raise InvalidInputError(f"obs must be a numpy array, got {type(obs).__name__}")
        if obs.dtype != np.float32:
            raise InvalidInputError(f"obs must be float32, got {obs.dtype}")
        if obs.ndim != 4 or obs.shape[1:] != OBS_SHAPE or obs.shape[0] < 1:
            raise InvalidInputError(f"obs must have shape (B, {', '.join(map(str, OBS_SHAPE))}) with B >= 1, "
                                    f"got {tuple(obs.shape)}")
        out = self._session.run(["logits"], {"obs": np.ascontiguousarray(obs)})[0]
        return np.asarray(out, dtype=np.float32)

    def predict_actions(self, obs: np.ndarray) -> np.ndarray:
        """The highest-scoring action (int64, ``(B,)``) per observation."""
        actions: np.ndarray = self.predict_logits(obs).argmax(axis=1).astype(np.int64)
        return actions

    __call__ = predict_logits

    def __repr__(self) -> str:
        return f"OnnxModel({str(self.path)!r}, preset={self.preset!r})"
