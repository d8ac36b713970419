"""The model's hyper-parameters and named presets, without torch: :class:`ModelConfig` and
:data:`PRESETS` (the networks themselves are in :mod:`lmstar.train.model`). The training config
(:mod:`lmstar.train.config`) checks its ``[model]`` table against them when it is read.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import Any, Dict, Mapping, Tuple

from .._lmstar import InvalidInputError

__all__ = ["ModelConfig", "PRESETS", "ARCHS", "OBSERVATIONS", "OBS_CHANNELS", "OBS_SIZE", "LOCAL_CHANNELS",
           "LOCAL_SIZE", "NUM_ACTIONS"]

#: Observation channels, side length and number of actions (docs/architecture.md, "Observations and the expert data").
OBS_CHANNELS = 10
OBS_SIZE = 32
NUM_ACTIONS = 5
#: Channels and side length of the agent-centred observation (lmstar._lmstar.local_observations).
LOCAL_CHANNELS = 8
LOCAL_SIZE = 11

#: The architectures: the paper's attention model and the MLP over the agent-centred observation.
ARCHS = ("lmstar", "local-mlp")
#: Which observation an input shape ``(in_channels, input_size)`` is.
OBSERVATIONS: Dict[Tuple[int, int], str] = {(OBS_CHANNELS, OBS_SIZE): "paper", (LOCAL_CHANNELS, LOCAL_SIZE): "local"}


@dataclass(frozen=True)
class ModelConfig:
    """Hyper-parameters of :class:`LmstarNet`; JSON round-trips through :meth:`to_json`.

    ``stage_channels[k]`` / ``stage_blocks[k]`` are the width and BasicBlock count of stage
    ``k``; stage 0 keeps the resolution and every later stage halves it. ``head_width`` is the
    hidden width of the two-layer head (the paper leaves it open; the paper preset uses
    ``token_width``).

    ``arch`` selects the network: ``"lmstar"`` (the fields above) or ``"local-mlp"``, whose
    hidden layer widths are ``mlp_hidden`` (the attention fields are then unused). The input is
    ``(in_channels, input_size, input_size)``: ``(10, 32)`` is the paper's observation,
    ``(8, 11)`` the agent-centred one (:attr:`observation`).
    """

    stem_channels: int = 32
    stage_channels: Tuple[int, ...] = (32, 64, 128)
    stage_blocks: Tuple[int, ...] = (3, 3, 3)
    tokens: int = 16
    token_width: int = 256
    layers: int = 16
    heads: int = 16
    mlp_width: int = 512
    head_width: int = 256
    dropout: float = 0.0
    in_channels: int = OBS_CHANNELS
    num_actions: int = NUM_ACTIONS
    input_size: int = OBS_SIZE
    arch: str = "lmstar"
    mlp_hidden: Tuple[int, ...] = (128, 64)

    def __post_init__(self) -> None:
        object.__setattr__(self, "stage_channels", tuple(int(c) for c in self.stage_channels))
        object.__setattr__(self, "stage_blocks", tuple(int(b) for b in self.stage_blocks))
        object.__setattr__(self, "mlp_hidden", tuple(int(w) for w in self.mlp_hidden))
        problems = []
        if self.arch not in ARCHS:
            problems.append(f"arch must be one of {', '.join(ARCHS)}, got {self.arch!r}")
        if (int(self.in_channels), int(self.input_size)) not in OBSERVATIONS:
            problems.append(f"input ({self.in_channels}, {self.input_size}, {self.input_size}) is no observation: "
                            "in_channels / input_size must be 10 / 32 (paper) or 8 / 11 (local)")
        if any(w < 1 for w in self.mlp_hidden):
            problems.append("every mlp_hidden width must be >= 1")
        if not self.stage_channels or len(self.stage_channels) != len(self.stage_blocks):
            problems.append("stage_channels and stage_blocks must be non-empty and of equal length")
        for name in ("stem_channels", "tokens", "token_width", "layers", "heads", "mlp_width",
                     "head_width", "in_channels", "num_actions", "input_size"):
            if int(getattr(self, name)) < 1:
                problems.append(f"{name} must be >= 1")
        if any(c < 1 for c in self.stage_channels) or any(b < 1 for b in self.stage_blocks):
            problems.append("every stage needs >= 1 channel and >= 1 block")
        if self.heads >= 1 and self.token_width % self.heads != 0:
            problems.append(f"token_width {self.token_width} is not divisible by heads {self.heads}")
        if not 0.0 <= self.dropout < 1.0:
            problems.append("dropout must be in [0, 1)")
        if self.arch == "lmstar" and self.input_size % (2 ** max(len(self.stage_channels) - 1, 0)) != 0:
            problems.append(f"input_size {self.input_size} is not divisible by the stages' downsampling")
        if problems:
            raise InvalidInputError("invalid model config: " + "; ".join(problems))

    @property
    def observation(self) -> str:
        """The observation the input is: ``"paper"`` (10 x 32 x 32) or ``"local"`` (8 x 11 x 11)."""
        return OBSERVATIONS[(int(self.in_channels), int(self.input_size))]

    @property
    def input_shape(self) -> Tuple[int, int, int]:
        """One observation's shape ``(in_channels, input_size, input_size)``."""
        return (int(self.in_channels), int(self.input_size), int(self.input_size))

    @property
    def feature_size(self) -> int:
        """Side length of the last stage's feature map (8 for the 32 x 32 input and 3 stages)."""
        return int(self.input_size // 2 ** (len(self.stage_channels) - 1))

    def to_dict(self) -> Dict[str, Any]:
        """A JSON-ready dict (tuples as lists)."""
        d = dataclasses.asdict(self)
        d["stage_channels"] = list(self.stage_channels)
        d["stage_blocks"] = list(self.stage_blocks)
        d["mlp_hidden"] = list(self.mlp_hidden)
        return d

    def to_json(self) -> str:
        """The config as compact JSON (stored in checkpoints and ONNX metadata)."""
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "ModelConfig":
        """Rebuilds a config; unknown keys raise :class:`lmstar.InvalidInputError`. Configs written
        before ``arch`` existed are the attention model (the defaults)."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise InvalidInputError(f"unknown model config key(s): {', '.join(unknown)}")
        return cls(**dict(d))

    @classmethod
    def from_json(cls, text: str) -> "ModelConfig":
        """Inverse of :meth:`to_json`."""
        return cls.from_dict(json.loads(text))


#: Named configurations. ``paper`` is the paper's model exactly (docs/architecture.md, "The
#: model, training and inference"); the ``cpu-*`` presets were chosen by measuring training
#: throughput and batch-1..64 inference latency on a 2-core CPU (see docs/benchmarks.md, "Model
#: inference and training"). ``local`` is the MLP over the agent-centred observation
#: (968 -> 128 -> 64 -> 5, 132,613 parameters).
PRESETS: Dict[str, ModelConfig] = {
    "paper": ModelConfig(),
    "cpu-small": ModelConfig(stem_channels=16, stage_channels=(16, 32, 64), stage_blocks=(1, 1, 1),
                             tokens=16, token_width=64, layers=2, heads=4, mlp_width=128, head_width=64),
    "cpu-tiny": ModelConfig(stem_channels=8, stage_channels=(8, 16, 32), stage_blocks=(1, 1, 1),
                            tokens=8, token_width=32, layers=1, heads=2, mlp_width=64, head_width=32),
    "local": ModelConfig(arch="local-mlp", in_channels=LOCAL_CHANNELS, input_size=LOCAL_SIZE, mlp_hidden=(128, 64)),
}
