"""The model of docs/architecture.md, "The model, training and inference": shapes, the shared
tokenizer, presets and the paper's size; and the MLP over the agent-centred observation (preset
``local``)."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

import lmstar  # noqa: E402
from lmstar.train.model import PRESETS, ModelConfig, LmstarNet, count_parameters, create_model  # noqa: E402

PAPER_PARAMETERS = 9_625_989  # documented in docs/architecture.md


def _formula(c: ModelConfig) -> int:
    """Trainable parameters of the paper architecture, counted layer by layer from the description
    (or of the local MLP: fully connected layers 968 -> hidden... -> 5)."""
    if c.arch == "local-mlp":
        widths = [c.in_channels * c.input_size ** 2, *c.mlp_hidden, c.num_actions]
        return sum(a * b + b for a, b in zip(widths, widths[1:]))

    def conv(cin: int, cout: int, k: int) -> int:
        return cin * cout * k * k

    def bn(ch: int) -> int:
        return 2 * ch  # weight and bias

    total = conv(c.in_channels, c.stem_channels, 3) + bn(c.stem_channels)
    cin = c.stem_channels
    for k, (width, blocks) in enumerate(zip(c.stage_channels, c.stage_blocks)):
        for b in range(blocks):
            first = b == 0
            stride = 2 if (first and k > 0) else 1
            total += conv(cin, width, 3) + bn(width) + conv(width, width, 3) + bn(width)
            if stride != 1 or cin != width:
                total += conv(cin, width, 1) + bn(width)
            cin = width
    d, m = c.token_width, c.mlp_width
    total += cin * c.tokens + cin * d                     # W_A, W_V
    total += d + (c.tokens + 1) * d                        # class token, position embeddings
    per_layer = (3 * d * d + 3 * d) + (d * d + d)          # attention in/out projections
    per_layer += (d * m + m) + (m * d + d) + 2 * (2 * d)   # MLP, two LayerNorms
    total += c.layers * per_layer + 2 * d                  # + final LayerNorm
    total += d * c.head_width + c.head_width + c.head_width * c.num_actions + c.num_actions
    return total


def test_paper_preset_is_the_spec() -> None:
    c = PRESETS["paper"]
    assert (c.stem_channels, c.stage_channels, c.stage_blocks) == (32, (32, 64, 128), (3, 3, 3))
    assert (c.tokens, c.token_width, c.layers, c.heads, c.mlp_width) == (16, 256, 16, 16, 512)
    assert c.feature_size == 8
    model = create_model("paper")
    assert count_parameters(model) == _formula(c) == PAPER_PARAMETERS


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_every_preset_matches_the_formula(preset: str) -> None:
    assert count_parameters(create_model(preset)) == _formula(PRESETS[preset])


@pytest.mark.parametrize("batch", [1, 3, 64])
def test_shapes_and_feature_map(batch: int) -> None:
    torch.manual_seed(0)
    model = create_model("cpu-tiny").eval()
    seen = {}

    def record(key: str):  # a forward hook that returns None keeps the module's output
        def hook(_m, _i, out) -> None:
            seen[key] = out.shape
        return hook

    model.stages.register_forward_hook(record("x"))
    model.tokenizer.register_forward_hook(record("t"))
    with torch.no_grad():
        out = model(torch.rand(batch, 10, 32, 32))
    c = model.config
    assert out.shape == (batch, 5) and out.dtype == torch.float32
    assert seen["x"] == (batch, c.stage_channels[-1], 8, 8)
    assert seen["t"] == (batch, c.tokens, c.token_width)
    assert torch.isfinite(out).all()


def test_tokenizer_softmax_is_over_pixels_and_weights_are_shared() -> None:
    torch.manual_seed(1)
    tok = create_model("cpu-tiny").tokenizer
    x = torch.rand(4, tok.w_a.in_features, 8, 8)
    attn = torch.softmax(tok.w_a(x.flatten(2).transpose(1, 2)), dim=1)
    assert torch.allclose(attn.sum(dim=1), torch.ones(4, tok.w_a.out_features))
    # The weights do not depend on the batch slot: each sample's tokens are the same alone or in a batch.
    together = tok(x)
    alone = torch.cat([tok(x[i:i + 1]) for i in range(4)])
    assert torch.allclose(together, alone, atol=1e-6)
    assert tok.w_a.weight.shape == (tok.w_a.out_features, tok.w_a.in_features)


def test_eval_output_does_not_depend_on_the_batch() -> None:
    torch.manual_seed(2)
    model = create_model("cpu-small").eval()
    x = torch.rand(5, 10, 32, 32)
    with torch.no_grad():
        full = model(x)
        single = torch.cat([model(x[i:i + 1]) for i in range(5)])
    assert torch.allclose(full, single, atol=1e-5)


def test_config_round_trips_and_rejects_bad_values() -> None:
    c = PRESETS["cpu-small"]
    assert ModelConfig.from_json(c.to_json()) == c
    model = LmstarNet(ModelConfig.from_json(c.to_json()))
    assert count_parameters(model) == _formula(c)
    with pytest.raises(lmstar.InvalidInputError, match="unknown model preset 'nope'"):
        create_model("nope")
    with pytest.raises(lmstar.InvalidInputError, match="not divisible by heads"):
        create_model("cpu-tiny", heads=3)
    with pytest.raises(lmstar.InvalidInputError, match="unknown model config key"):
        ModelConfig.from_dict({"channels": 3})
    assert create_model("cpu-tiny", layers=3).config.layers == 3


def test_local_preset_is_the_small_mlp() -> None:
    c = PRESETS["local"]
    assert (c.arch, c.in_channels, c.input_size, c.mlp_hidden) == ("local-mlp", 8, 11, (128, 64))
    assert c.observation == "local" and c.input_shape == (8, 11, 11)
    assert PRESETS["paper"].observation == "paper" and PRESETS["cpu-tiny"].arch == "lmstar"
    model = create_model("local").eval()
    layers = [m for m in model.mlp if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in layers] == [(968, 128), (128, 64), (64, 5)]
    assert count_parameters(model) == 132_613
    torch.manual_seed(3)
    x = torch.rand(6, 8, 11, 11)
    with torch.no_grad():
        out = model(x)
        single = torch.cat([model(x[i:i + 1]) for i in range(6)])
    assert out.shape == (6, 5) and torch.allclose(out, single, atol=1e-6)
    assert create_model("local", mlp_hidden=[256, 64]).mlp[1].out_features == 256


def test_local_config_round_trips_and_old_configs_are_the_attention_model() -> None:
    c = PRESETS["local"]
    assert ModelConfig.from_json(c.to_json()) == c
    old = {k: v for k, v in PRESETS["cpu-tiny"].to_dict().items() if k not in ("arch", "mlp_hidden")}
    assert ModelConfig.from_dict(old) == PRESETS["cpu-tiny"]  # written before `arch` existed
    with pytest.raises(lmstar.InvalidInputError, match="arch must be one of"):
        ModelConfig(arch="cnn")
    with pytest.raises(lmstar.InvalidInputError, match="is no observation"):
        ModelConfig(arch="local-mlp", in_channels=8, input_size=12)
    with pytest.raises(lmstar.InvalidInputError, match="mlp_hidden"):
        ModelConfig(arch="local-mlp", in_channels=8, input_size=11, mlp_hidden=(0,))
