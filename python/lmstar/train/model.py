"""The models that predict an agent's next action from its observation.

Two architectures (:attr:`ModelConfig.arch`), both with ``(B, 5)`` logits in the fixed action
order ``0 wait, 1 up, 2 down, 3 left, 4 right``:

- ``"lmstar"`` (docs/architecture.md, "The model, training and inference", the default): the
  attention model over the whole-map ``(B, 10, 32, 32)`` float32 observation of section 4
  (presets ``paper``, ``cpu-small``, ``cpu-tiny``);
- ``"local-mlp"``: a small MLP over the agent-centred ``(B, 8, 11, 11)`` observation
  (:func:`lmstar._lmstar.local_observations`, any map size): flatten -> ``mlp_hidden`` fully
  connected ReLU layers -> 5 logits (preset ``local``). An MLP rather than a CNN because the
  core runs it per query: measured ~10 us at batch 1 in tract, a small CNN 2-10x slower.

The attention network, in order:

- **stem**: conv 3x3 (10 -> ``stem_channels``) + BatchNorm + ReLU;
- **ResNet stages** of BasicBlocks; every stage after the first halves the resolution
  (32 x 32 -> 16 x 16 -> 8 x 8 with three stages);
- **static tokenizer** (Visual Transformer): for the feature map ``X`` (pixels x channels),
  ``A = softmax_over_pixels(X W_A)``, ``V = X W_V``, tokens ``T = A^T V`` (``tokens`` x
  ``token_width``). ``W_A`` and ``W_V`` are shared by every sample of a batch;
- a learnable **class token** is prepended, learnable **position embeddings** are added, then a
  **transformer encoder** (pre-norm layers, attention scaled by ``1/sqrt(head width)``);
- **head**: FC -> ReLU -> FC on the class token -> 5 logits.

Every preset (:data:`PRESETS`) is a :class:`ModelConfig` of :class:`LmstarNet`; ``paper`` is the
paper's. Both live in :mod:`lmstar.train.presets`, which needs no torch. This module needs torch
(the ``train`` extra); planning uses the exported ONNX file through
:mod:`lmstar.learned.onnx` instead.
"""

from __future__ import annotations

from typing import Any, List

import torch
from torch import Tensor, nn

from .._lmstar import InvalidInputError
from .presets import (ARCHS, LOCAL_CHANNELS, LOCAL_SIZE, NUM_ACTIONS, OBS_CHANNELS, OBS_SIZE, OBSERVATIONS,
                      PRESETS, ModelConfig)

__all__ = ["ModelConfig", "PRESETS", "ARCHS", "OBSERVATIONS", "LmstarNet", "create_model", "count_parameters",
           "OBS_CHANNELS", "OBS_SIZE", "LOCAL_CHANNELS", "LOCAL_SIZE", "NUM_ACTIONS"]

class BasicBlock(nn.Module):
    """ResNet BasicBlock: two 3x3 conv + BN, identity (or 1x1 conv + BN) shortcut, ReLU."""

    def __init__(self, c_in: int, c_out: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(c_out)
        self.shortcut: nn.Module = nn.Identity()
        if stride != 1 or c_in != c_out:
            self.shortcut = nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride=stride, bias=False),
                                          nn.BatchNorm2d(c_out))

    def forward(self, x: Tensor) -> Tensor:
        y = torch.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return torch.relu(y + self.shortcut(x))


class StaticTokenizer(nn.Module):
    """Visual-Transformer static tokenizer: ``T = softmax_over_pixels(X W_A)^T (X W_V)``.

    Maps a ``(B, C, H, W)`` feature map to ``(B, tokens, token_width)``. The weights are
    ordinary parameters shared by the whole batch (any batch size works).
    """

    def __init__(self, channels: int, tokens: int, token_width: int) -> None:
        super().__init__()
        self.w_a = nn.Linear(channels, tokens, bias=False)
        self.w_v = nn.Linear(channels, token_width, bias=False)

    def forward(self, x: Tensor) -> Tensor:
        pixels = x.flatten(2).transpose(1, 2)              # (B, HW, C)
        attn = torch.softmax(self.w_a(pixels), dim=1)      # (B, HW, L), softmax over pixels
        values = self.w_v(pixels)                          # (B, HW, C_T)
        tokens: Tensor = attn.transpose(1, 2) @ values     # (B, L, C_T)
        return tokens


class LmstarNet(nn.Module):
    """The policy network of one :class:`ModelConfig`: ``(B, C, S, S) -> (B, 5)``.

    With ``arch = "lmstar"`` the model of docs/architecture.md, "The model, training and
    inference" over ``(B, 10, 32, 32)``; with ``arch = "local-mlp"`` the MLP (``self.mlp``:
    Flatten, then Linear + ReLU per ``mlp_hidden`` width, then Linear to the logits) over
    ``(B, 8, 11, 11)``.
    """

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        c = config
        if c.arch == "local-mlp":
            layers: List[nn.Module] = [nn.Flatten()]
            width = c.in_channels * c.input_size * c.input_size
            for hidden in c.mlp_hidden:
                layers += [nn.Linear(width, hidden), nn.ReLU(inplace=True)]
                width = hidden
            layers.append(nn.Linear(width, c.num_actions))
            self.mlp = nn.Sequential(*layers)
            return
        self.stem = nn.Sequential(nn.Conv2d(c.in_channels, c.stem_channels, 3, padding=1, bias=False),
                                  nn.BatchNorm2d(c.stem_channels), nn.ReLU(inplace=True))
        stages = []
        c_in = c.stem_channels
        for k, (width, n_blocks) in enumerate(zip(c.stage_channels, c.stage_blocks)):
            stride = 1 if k == 0 else 2
            blocks = [BasicBlock(c_in, width, stride)] + [BasicBlock(width, width, 1) for _ in range(n_blocks - 1)]
            stages.append(nn.Sequential(*blocks))
            c_in = width
        self.stages = nn.Sequential(*stages)
        self.tokenizer = StaticTokenizer(c_in, c.tokens, c.token_width)
        self.class_token = nn.Parameter(torch.zeros(1, 1, c.token_width))
        self.position = nn.Parameter(torch.zeros(1, c.tokens + 1, c.token_width))
        layer = nn.TransformerEncoderLayer(c.token_width, c.heads, c.mlp_width, c.dropout,
                                           activation="gelu", batch_first=True, norm_first=True)
        self.encoder = nn.TransformerEncoder(layer, c.layers, norm=nn.LayerNorm(c.token_width),
                                             enable_nested_tensor=False)
        self.head = nn.Sequential(nn.Linear(c.token_width, c.head_width), nn.ReLU(inplace=True),
                                  nn.Linear(c.head_width, c.num_actions))
        nn.init.trunc_normal_(self.class_token, std=0.02)
        nn.init.trunc_normal_(self.position, std=0.02)

    def forward(self, obs: Tensor) -> Tensor:
        """Logits ``(B, num_actions)`` for observations ``(B, in_channels, input_size, input_size)``."""
        if self.config.arch == "local-mlp":
            mlp_out: Tensor = self.mlp(obs)
            return mlp_out
        x = self.stages(self.stem(obs))
        tokens = self.tokenizer(x)
        cls = self.class_token.expand(tokens.shape[0], -1, -1)
        z = self.encoder(torch.cat([cls, tokens], dim=1) + self.position)
        out: Tensor = self.head(z[:, 0])
        return out


def create_model(preset: str = "paper", **overrides: Any) -> LmstarNet:
    """Builds a freshly initialised model from a preset name, with optional field overrides.

    >>> create_model("cpu-tiny")(torch.zeros(2, 10, 32, 32)).shape
    torch.Size([2, 5])
    >>> create_model("local")(torch.zeros(2, 8, 11, 11)).shape
    torch.Size([2, 5])
    """
    if preset not in PRESETS:
        raise InvalidInputError(f"unknown model preset {preset!r}; choose one of {', '.join(PRESETS)}")
    config = PRESETS[preset]
    if overrides:
        config = ModelConfig.from_dict({**config.to_dict(), **overrides})
    return LmstarNet(config)


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters (BatchNorm running statistics excluded)."""
    return int(sum(p.numel() for p in model.parameters() if p.requires_grad))
