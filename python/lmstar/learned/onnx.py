"""Running an exported model with ONNX Runtime only (no torch): what LM* calls while planning.

    >>> from lmstar.learned.onnx import OnnxModel
    >>> model = OnnxModel("model.onnx", threads=1)        # doctest: +SKIP
    >>> logits = model.predict_logits(obs)                 # obs: float32 (B, 10, 32, 32)  # doctest: +SKIP

The observation is the one the graph's input records: the paper's whole-map ``(B, 10, 32, 32)``
or the agent-centred ``(B, 8, 11, 11)`` (``model.observation`` is ``"paper"`` or ``"local"``).
Actions are ``0 wait, 1 up, 2 down, 3 left, 4 right``. This module imports numpy and
onnxruntime, never torch, so planning works without the ``train`` extra.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict, Optional, Sequence, Tuple

import numpy as np

from .._lmstar import InvalidInputError

__all__ = ["OnnxModel", "OBS_SHAPE", "LOCAL_OBS_SHAPE", "OBS_SHAPES", "NUM_ACTIONS", "log_probabilities"]

#: Shape of one observation (docs/architecture.md, "Observations and the expert data") and the number of actions.
OBS_SHAPE = (10, 32, 32)
NUM_ACTIONS = 5
#: Shape of one agent-centred observation (lmstar._lmstar.local_observations).
LOCAL_OBS_SHAPE = (8, 11, 11)
#: The observations a model may take, by shape.
OBS_SHAPES: Dict[Tuple[int, ...], str] = {OBS_SHAPE: "paper", LOCAL_OBS_SHAPE: "local"}



def log_probabilities(logits: Any) -> Any:
    """Row-wise log-softmax of ``(B, 5)`` logits (the scores LM* adds its priors to), in the
    logits' float dtype."""
    scores = logits - logits.max(axis=1, keepdims=True)
    scores -= np.log(np.exp(scores).sum(axis=1, keepdims=True))
    return scores


class OnnxModel:
    """An exported lmstar policy (``lmstar export``) in an ONNX Runtime session.

    ``threads`` sets ONNX Runtime's intra-op threads (None: its default, all cores; 1 is the
    fastest per call when several searches run in parallel). ``providers`` defaults to the CPU.
    A missing or invalid file, or a graph that is not ``obs (B,10,32,32) -> logits (B,5)`` or
    ``obs (B,8,11,11) -> logits (B,5)``, raises :class:`lmstar.InvalidInputError` naming the
    file. ``obs_shape`` is the shape of one observation the graph takes.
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
        shape = tuple(inputs[0].shape[1:])
        if shape not in OBS_SHAPES or len(inputs[0].shape) != 4 or inputs[0].type != "tensor(float)":
            raise InvalidInputError(f"{self.path}: input 'obs' is {inputs[0].type} {inputs[0].shape}, expected float32 "
                                    + " or ".join(f"(B, {', '.join(map(str, s))})" for s in OBS_SHAPES))
        self.obs_shape: Tuple[int, int, int] = (int(shape[0]), int(shape[1]), int(shape[2]))
        self.metadata: Dict[str, str] = dict(self._session.get_modelmeta().custom_metadata_map)

    @property
    def observation(self) -> str:
        """``"paper"`` (10 x 32 x 32) or ``"local"`` (8 x 11 x 11): the observation the graph takes."""
        return OBS_SHAPES[self.obs_shape]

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
        """Logits ``(B, 5)`` float32 for observations ``obs`` float32 ``(B, *obs_shape)``, B >= 1."""
        if not isinstance(obs, np.ndarray):
            raise InvalidInputError(f"obs must be a numpy array, got {type(obs).__name__}")
        if obs.dtype != np.float32:
            raise InvalidInputError(f"obs must be float32, got {obs.dtype}")
        if obs.ndim != 4 or obs.shape[1:] != self.obs_shape or obs.shape[0] < 1:
            raise InvalidInputError(f"obs must have shape (B, {', '.join(map(str, self.obs_shape))}) with B >= 1, "
                                    f"got {tuple(obs.shape)}")
        out = self._session.run(["logits"], {"obs": np.ascontiguousarray(obs)})[0]
        return np.asarray(out, dtype=np.float32)

    def predict_actions(self, obs: np.ndarray) -> np.ndarray:
        """The highest-scoring action (int64, ``(B,)``) per observation."""
        actions: np.ndarray = self.predict_logits(obs).argmax(axis=1).astype(np.int64)
        return actions

    __call__ = predict_logits

    def __repr__(self) -> str:
        return f"OnnxModel({str(self.path)!r}, preset={self.preset!r}, observation={self.observation!r})"
