"""``lmstar train`` and ``lmstar export`` from the command line: outputs and one-line errors."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")

from lmstar.cli import main  # noqa: E402
from lmstar.learned.onnx import OnnxModel  # noqa: E402


def _run(argv, capsys) -> tuple:
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


def test_train_resume_and_export(write_config, tmp_path: Path, capsys) -> None:
    config = write_config(optim={"epochs": 1})
    out = tmp_path / "run"
    code, text, _ = _run(["train", "--config", str(config), "--out", str(out), "--no-progress",
                          "train.max_steps=3"], capsys)
    assert code == 0 and "stopped at step 3" in text and "--resume" in text
    code, text, _ = _run(["train", "--config", str(config), "--out", str(out), "--resume", "--no-progress"], capsys)
    assert code == 0 and "finished 1 epochs (15 steps)" in text and "held-out acc" in text
    onnx_path = tmp_path / "model.onnx"
    code, text, _ = _run(["export", str(out / "checkpoint.safetensors"), "-o", str(onnx_path)], capsys)
    assert code == 0 and "ONNX Runtime matches torch" in text
    logits = OnnxModel(onnx_path).predict_logits(np.zeros((2, 10, 32, 32), np.float32))
    assert logits.shape == (2, 5)


@pytest.mark.parametrize("case, message", [
    ("bad_key", "optim.learnrate: unknown key"),
    ("bad_override", "optim.lr: must be a number"),
    ("missing_config", "cannot read the config"),
    ("corrupt_export", "not a readable lmstar checkpoint"),
    ("missing_export", "no such checkpoint file"),
])
def test_bad_input_is_one_line_exit_2(case: str, message: str, write_config, tmp_path: Path, capsys) -> None:
    config = write_config()
    argv = {
        "bad_key": ["train", "--config", str(write_config("k.toml", optim={"learnrate": 1.0}))],
        "bad_override": ["train", "--config", str(config), "optim.lr=fast"],
        "missing_config": ["train", "--config", str(tmp_path / "none.toml")],
        "corrupt_export": ["export", str(config), "-o", str(tmp_path / "m.onnx")],
        "missing_export": ["export", str(tmp_path / "none.safetensors"), "-o", str(tmp_path / "m.onnx")],
    }[case]
    code, _, err = _run(argv + ["--out", str(tmp_path / "o")] if argv[0] == "train" else argv, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lmstar: error: ") and message in lines[0], err


def test_without_torch_train_names_the_extra(write_config) -> None:
    code = textwrap.dedent(f"""
        import sys
        sys.modules["torch"] = None
        from lmstar.cli import main
        sys.exit(main(["train", "--config", {str(write_config())!r}]))
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("lmstar: error: torch is not installed; install the train extra: "
                                   "pip install 'lmstar[train]'")
