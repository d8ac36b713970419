"""Top-1 agreement with the expert against the number of training samples (docs/model-card.md).

Trains the ``local`` preset (``configs/train/local.toml`` unless ``--config``) on random subsets
of ``SIZES`` interacting training samples (``data.max_train_samples``; 0 = every sample), exports
each model and measures it with ``lmstar accuracy`` on every evaluation folder (``--eval``,
``--split all``: data sets the training never saw). Each size is a folder under ``--out``; a
size whose ``accuracy.json`` exists is not trained again, so a killed run resumes. Writes
``scaling.json`` and ``scaling.png`` (interacting samples: the model against ``phi_i`` and
``avoid``, one line per evaluation folder).

    python benches/accuracy_vs_samples.py --out runs/scaling --data runs/expert-local \\
        --extra runs/expert-room runs/expert-maze --eval runs/expert-fresh runs/fresh-room runs/fresh-maze \\
        --sizes 25000 100000 400000 0 [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any, Dict, List


def _train_one(config: Path, out: Path, data: str, extra: List[str], size: int, overrides: List[str]) -> Path:
    from lmstar.train.config import load_config
    from lmstar.train.export import export_checkpoint
    from lmstar.train.loop import train

    ov = [f"data.dir={json.dumps(data)}", f"data.extra_dirs={json.dumps(extra)}",
          f"data.max_train_samples={size}", *overrides]
    cfg = load_config(config, ov)
    train(cfg, out, resume=(out / "checkpoint.safetensors").exists(), progress=False)
    onnx = out / "model.onnx"
    export_checkpoint(out / "checkpoint.safetensors", onnx)
    return onnx


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path, help="folder of the runs (resumable)")
    ap.add_argument("--config", type=Path, default=Path("configs/train/local.toml"))
    ap.add_argument("--data", required=True, help="training data-set folder (data.dir)")
    ap.add_argument("--extra", nargs="*", default=[], help="more training folders (data.extra_dirs)")
    ap.add_argument("--eval", nargs="+", required=True, help="evaluation data-set folders (split all)")
    ap.add_argument("--sizes", nargs="+", type=int, required=True, help="training sample counts (0 = all)")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", dest="overrides",
                    help="more training overrides (as for lmstar train)")
    args = ap.parse_args()

    from lmstar.learned.accuracy import accuracy

    points: List[Dict[str, Any]] = []
    for size in args.sizes:
        run = args.out / f"samples-{size or 'all'}"
        done = run / "accuracy.json"
        if done.exists():
            points.append(json.loads(done.read_text()))
            continue
        run.mkdir(parents=True, exist_ok=True)
        onnx = _train_one(args.config, run, args.data, list(args.extra), size, list(args.overrides))
        metrics = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines() if line.strip()]
        trained_on = next((m.get("train_samples") for m in reversed(metrics) if m.get("train_samples")), None)
        point: Dict[str, Any] = {"max_train_samples": size, "train_samples": trained_on, "eval": {}}
        for folder in args.eval:
            r = accuracy(folder, onnx, split="all")
            point["eval"][folder] = {"samples": r["samples"], "interacting": r["interacting"],
                                     **{k: r[k] for k in ("model", "phi", "avoid")}}
            print(f"{size or 'all'} samples, {folder}: model {r['model']['interacting']:.4f}, "
                  f"phi {r['phi']['interacting']:.4f}, avoid {r['avoid']['interacting']:.4f} (interacting)")
        done.write_text(json.dumps(point, indent=1) + "\n")
        points.append(point)
    (args.out / "scaling.json").write_text(json.dumps(points, indent=1) + "\n")
    _plot(points, args.out / "scaling.png")
    print(f"wrote {args.out / 'scaling.json'} and {args.out / 'scaling.png'}")


def _plot(points: List[Dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = sorted((p for p in points if p.get("train_samples")), key=lambda p: p["train_samples"])
    if not pts:
        return
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for i, folder in enumerate(pts[0]["eval"]):
        color = f"C{i}"
        xs = [p["train_samples"] for p in pts]
        ax.plot(xs, [100 * p["eval"][folder]["model"]["interacting"] for p in pts], "o-", color=color,
                label=f"model, {Path(folder).name}")
        ev = pts[-1]["eval"][folder]
        ax.axhline(100 * ev["phi"]["interacting"], color=color, ls=":", lw=1)
        ax.axhline(100 * ev["avoid"]["interacting"], color=color, ls="--", lw=1)
    ax.set_xscale("log")
    ax.set_xlabel("interacting training samples")
    ax.set_ylabel("top-1 agreement with the expert (%)")
    ax.set_title("interacting samples of fresh maps (dotted: phi_i, dashed: avoid)", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
