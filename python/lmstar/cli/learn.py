"""The ``lmstar train``, ``lmstar export`` and ``lmstar accuracy`` commands (registered by
:mod:`lmstar.cli`).

``lmstar train --config configs/train/<name>.toml [--resume] [--out DIR] [section.key=value ...]``
trains (or continues) a model; under ``torchrun --nproc_per_node=K -m lmstar train ...`` every
process runs it and rank 0 writes the files. ``lmstar export CHECKPOINT... -o model.onnx`` writes
the ONNX policy that planning uses (several local checkpoints: the mean of their logits). Torch
is imported only inside the handlers: without it the commands fail with one line naming the
``train`` extra. ``lmstar accuracy DATA_DIR [--model M.onnx]`` (:mod:`lmstar.learned.accuracy`)
compares a model, ``phi_i`` and ``avoid`` with the expert on held-out maps and needs no torch.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

from .._lmstar import InvalidInputError
from .common import nonnegative_float, nonnegative_int, number, positive_int

__all__ = ["register"]

_TRAIN_EXTRA = "install the train extra: pip install 'lmstar[train]'"


def _require_torch() -> None:
    for module in ("torch", "safetensors", "onnx"):
        try:
            __import__(module)
        except ImportError:
            raise InvalidInputError(f"{module} is not installed; {_TRAIN_EXTRA}") from None


def register(sub: Any) -> None:
    """Adds the ``train``, ``export`` and ``accuracy`` sub-commands to the ``lmstar`` sub-parsers."""
    p = sub.add_parser("train", help="train the attention model on expert data",
                       description="Train (or with --resume continue) the model that a TOML config describes. "
                                   "Writes DIR/checkpoint.safetensors, DIR/metrics.jsonl and DIR/curves.png. "
                                   "Multi-GPU / multi-node: torchrun --nproc_per_node=K -m lmstar train ...")
    p.add_argument("--config", required=True, metavar="CONFIG.toml",
                   help="training config, e.g. configs/train/paper.toml")
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default: runs/<config name>)")
    p.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.safetensors")
    p.add_argument("--no-progress", action="store_true", help="no progress bar or per-epoch lines")
    p.add_argument("overrides", nargs="*", metavar="SECTION.KEY=VALUE",
                   help="config overrides as TOML values, e.g. optim.lr=0.001 train.max_steps=100")
    p.set_defaults(run=_cmd_train)

    p = sub.add_parser("export", help="export a trained checkpoint to ONNX for planning",
                       description="Write the model of a training checkpoint as ONNX: input 'obs' float32 "
                                   "(B,10,32,32), or (B,8,11,11) for the local preset, output 'logits' (B,5), "
                                   "dynamic batch; checked against torch. Several checkpoints of the local "
                                   "preset (e.g. one training with other seeds) are written as one MLP whose "
                                   "logits are the mean of theirs; --mirror adds their mirror images to "
                                   "that mean.")
    p.add_argument("checkpoint", nargs="+", metavar="CHECKPOINT",
                   help="checkpoint.safetensors written by lmstar train (several: their mean, local preset only)")
    p.add_argument("-o", "--output", required=True, metavar="MODEL.onnx", help="the ONNX file to write")
    p.add_argument("--mirror", default="none", choices=("none", "lr", "ud", "all"),
                   help="also average each checkpoint's mirror images (local preset): lr left-right, ud "
                        "up-down, all both and the half turn; every copy keeps the expert's tie order of "
                        "vertical before horizontal moves (default: none)")
    p.add_argument("--opset", type=int, default=17, help="ONNX opset, >= 17 (default: 17)")
    p.add_argument("--no-verify", action="store_true", help="skip the ONNX Runtime vs torch comparison")
    p.set_defaults(run=_cmd_export)
    _register_accuracy(sub)


def _cmd_train(args: argparse.Namespace) -> int:
    _require_torch()
    from ..train.loop import train
    from ..train.config import load_config

    config_path = Path(args.config)
    cfg = load_config(config_path, args.overrides)
    out = Path(args.out) if args.out is not None else Path("runs") / config_path.stem
    result = train(cfg, out, resume=args.resume, progress=not args.no_progress)
    if int(os.environ.get("RANK", "0")) != 0:
        return 0
    if result.finished:
        last = result.history[-1] if result.history else {}
        summary = (f"train acc {last['train_acc']:.4f}, held-out acc {last['test_acc']:.4f}, optimal policy "
                   f"{last['optimal_policy_acc']:.4f}" if last else "nothing left to do")
        print(f"finished {result.epoch} epochs ({result.step} steps): {summary}; wrote {result.checkpoint}")
    else:
        print(f"stopped at step {result.step} (epoch {result.epoch + 1}, train.max_steps); wrote {result.checkpoint}; "
              f"continue with: lmstar train --config {args.config} --out {out} --resume")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    _require_torch()
    from ..train.export import export_checkpoints

    from ..learned.onnx import OnnxModel

    diff = export_checkpoints(args.checkpoint, args.output, mirror=args.mirror, opset=args.opset,
                              verify=not args.no_verify)
    check = "" if args.no_verify else f"; ONNX Runtime matches torch within {diff:.1e}"
    shape = ",".join(map(str, OnnxModel(args.output, threads=1).obs_shape))
    n = len(args.checkpoint)
    mean = f", the mean of {n} checkpoints" if n > 1 else ""
    if args.mirror != "none":
        mean = (f"{mean} and their" if n > 1 else ", the mean of the checkpoint and its") + \
            f" mirror images ({args.mirror})"
    print(f"wrote {args.output} (opset {args.opset}, input obs (B,{shape}) -> logits (B,5){mean}{check})")
    return 0


def _fraction_arg(text: str) -> float:
    value = number(text)
    if not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError(f"must be in (0, 1), got {text}")
    return value


def _register_accuracy(sub: Any) -> None:
    from ..dataset.samples import DEFAULT_RADIUS, LABELS
    from ..learned.accuracy import SPLITS

    p = sub.add_parser("accuracy", help="agreement of a model, phi_i and avoid with the expert's actions",
                       description="Top-1 agreement with the expert's next action of an exported model, the "
                                   "optimal policy phi_i and the avoid policy on the samples of an expert data "
                                   "set (by default its held-out maps, as the trainer splits them), on all and "
                                   "on interacting samples, with paired standard errors. Needs no torch.")
    p.add_argument("data_dir", metavar="DATA_DIR", help="expert data-set folder (lmstar data generate)")
    p.add_argument("--model", default=None, metavar="MODEL.onnx",
                   help="an exported model, or the name of a shipped one (default: the shipped default model)")
    p.add_argument("--split", default="test", choices=SPLITS,
                   help="test: the held-out maps of the trainer's split (default); train: its training maps; "
                        "all: every map")
    p.add_argument("--seed", type=nonnegative_int, default=0, metavar="S",
                   help="data seed of the split by map and the sample draw, the trainer's data.seed (default: 0)")
    p.add_argument("--test-fraction", type=_fraction_arg, default=0.1, metavar="F",
                   help="share of held-out maps, the trainer's data.test_fraction (default: 0.1)")
    p.add_argument("--max-samples", type=nonnegative_int, default=0, metavar="K",
                   help="evaluate a random subset of K samples (default: all)")
    p.add_argument("--radius", type=nonnegative_int, default=DEFAULT_RADIUS, metavar="R",
                   help=f"'interacting': another agent within R steps (default: {DEFAULT_RADIUS})")
    p.add_argument("--base-prior", type=nonnegative_float, default=0.0, metavar="B",
                   help="add B to the model's log-probability of avoid's action before the best action is taken "
                        "(default: 0)")
    p.add_argument("--label", default="expert", choices=LABELS,
                   help="agree with the expert's action (default) or with the look-ahead training target "
                        "(a shortest move clear of the others' expert paths), the trainer's data.label")
    p.add_argument("--horizon", type=positive_int, default=3, metavar="H",
                   help="steps the look-ahead target looks ahead, the trainer's data.horizon (default: 3)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=_cmd_accuracy)


def _cmd_accuracy(args: argparse.Namespace) -> int:
    from ..learned.accuracy import accuracy, format_accuracy

    report = accuracy(args.data_dir, args.model, split=args.split, max_samples=args.max_samples, seed=args.seed,
                      test_fraction=args.test_fraction, radius=args.radius, base_prior=args.base_prior,
                      label=args.label, horizon=args.horizon)
    print(json.dumps(report, indent=1) if args.json else format_accuracy(report))
    return 0
