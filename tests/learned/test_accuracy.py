"""``lmstar accuracy``: the report's keys and fractions, phi / model / avoid against direct
computations, the paired standard error, no torch, and one-line errors (exit 2)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import lmstar
from tests.helpers import interacting_mask
from lmstar.learned.policy import default_model_path
from lmstar import _lmstar
from lmstar.learned.accuracy import accuracy, legal_actions
from lmstar.dataset.samples import ExpertSamples, read_solved, split_instances

DELTAS = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1))


@pytest.fixture(scope="module")
def local_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An (untrained, seeded) local-preset model exported to ONNX."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("onnx")
    from lmstar.train.export import export_model
    from lmstar.train.model import create_model

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("acc") / "local.onnx"
    export_model(create_model("local"), path, preset="local")
    return path




def _check_fractions(r: dict) -> None:
    for key in ("model", "model_shortest", "phi", "avoid", "expert_shortest"):
        for part in ("all", "interacting"):
            assert 0.0 <= r[key][part] <= 1.0, (key, part, r[key])


def test_json_report_matches_direct_computations(expert_dir: Path, local_model: Path, lmstar_cli) -> None:
    run = lmstar_cli("accuracy", expert_dir, "--model", local_model, "--json", "--test-fraction", "0.3")
    assert run.code == 0, run.err
    r = json.loads(run.out)
    assert {"samples", "interacting", "model", "phi", "avoid", "paired", "by_p"} <= set(r)
    _check_fractions(r)
    assert r["model_observation"] == "local" and r["model_runtime"] == f"core (native MLP, {_lmstar.native_kernel()})"
    # The same held-out maps as the trainer's split, every sample of the 30 % / 30 % rule.
    test = split_instances(expert_dir, test_fraction=0.3, seed=0)[1]
    samples = ExpertSamples(test, seed=0)
    expert, optimal = samples.labels()
    inter = interacting_mask(test, samples.samples)
    assert r["samples"] == len(samples) and r["interacting"] == int(inter.sum()) > 0
    assert r["maps"] == len({i.map_index for i in test})
    assert math.isclose(r["phi"]["all"], float((expert == optimal).mean()))
    assert math.isclose(r["phi"]["interacting"], float((expert == optimal)[inter].mean()))
    # The model: its best legal move (checked against the maps), run directly in the core.
    local = ExpertSamples(test, seed=0, observation="local", interacting_only=False)
    obs, e2, _, avoid, shortest, inter2 = local.local_batch(np.arange(len(local)))
    assert np.array_equal(e2, expert) and np.array_equal(inter2, inter)
    legal = np.zeros((len(local), 5), dtype=bool)
    for b, (k, t, a) in enumerate(local.samples):
        grid, (row, col) = test[k].grid, test[k].paths[t, a]
        for j, (dr, dc) in enumerate(DELTAS):
            rr, cc = row + dr, col + dc
            legal[b, j] = 0 <= rr < grid.shape[0] and 0 <= cc < grid.shape[1] and grid[rr, cc]
    assert np.array_equal(legal, legal_actions(obs))
    logits = np.asarray(_lmstar.NativeModel(str(local_model)).predict_logits(obs), dtype=np.float64)
    model_ok = np.where(legal, logits, -np.inf).argmax(1) == expert
    assert math.isclose(r["model"]["all"], float(model_ok.mean()))
    assert math.isclose(r["model"]["interacting"], float(model_ok[inter].mean()))
    assert math.isclose(r["avoid"]["interacting"], float((avoid == expert)[inter].mean()))
    assert math.isclose(r["expert_shortest"]["all"], float(shortest[np.arange(len(local)), expert].mean()))
    # The paired standard error of model - phi on the interacting samples.
    d = model_ok[inter].astype(float) - (optimal == expert)[inter].astype(float)
    paired = r["paired"]["model-phi"]
    assert math.isclose(paired["diff"], d.mean(), abs_tol=1e-12)
    assert math.isclose(paired["se"], d.std(ddof=1) / math.sqrt(len(d)), rel_tol=1e-9, abs_tol=1e-12)
    assert {"model-phi", "model-avoid"} == set(r["paired"])
    # Per obstacle probability: the parts add up to the totals.
    assert sum(c["samples"] for c in r["by_p"].values()) == r["samples"]
    assert sum(c["phi"]["correct_interacting"] for c in r["by_p"].values()) == r["phi"]["correct_interacting"]
    assert set(r["by_p"]) == {f"{i.p:.1f}" for i in test}


PAPER_MODEL = default_model_path().parent / "lmstar-cpu-tiny.onnx"


def test_the_shipped_paper_model_without_torch_and_the_table(expert_dir: Path, tmp_path: Path) -> None:
    code = textwrap.dedent(f"""
        import sys
        sys.modules["torch"] = None  # any 'import torch' now raises ImportError
        from lmstar.cli import main
        code = main(["accuracy", {str(expert_dir)!r}, "--json", "--split", "all", "--max-samples", "300",
                     "--model", {str(PAPER_MODEL)!r}])
        assert sys.modules["torch"] is None
        sys.exit(code)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    assert r["model_observation"] == "paper" and r["model_runtime"] == "onnxruntime"
    assert r["split"] == "all" and r["samples"] == 300 and r["maps"] == 8
    _check_fractions(r)
    # --split all, no subset: every sample of every map.
    full = accuracy(expert_dir, split="all")
    assert full["samples"] == len(ExpertSamples(read_solved(expert_dir), seed=0))
    from lmstar.learned.accuracy import format_accuracy

    text = format_accuracy(full)
    assert "phi_i (optimal policy)" in text and "model - phi_i" in text and "interacting" in text


def test_bad_input_is_one_line_exit_2(expert_dir: Path, tmp_path: Path, lmstar_cli) -> None:
    lmstar_cli("accuracy", tmp_path / "none").assert_bad_input("none", "no such data-set folder")
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / "shard-00000.parquet").write_bytes(b"not parquet")
    lmstar_cli("accuracy", corrupt).assert_bad_input("shard-00000.parquet")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a model")
    lmstar_cli("accuracy", expert_dir, "--model", junk).assert_bad_input("junk.onnx")
    lmstar_cli("accuracy", expert_dir, "--model", tmp_path / "nope.onnx").assert_bad_input("nope.onnx",
                                                                                         "no such model file")
    lmstar_cli("accuracy", expert_dir, "--split", "validation").assert_bad_input("--split")
    lmstar_cli("accuracy", expert_dir, "--base-prior", "-1").assert_bad_input("--base-prior")
    lmstar_cli("accuracy", expert_dir, "--base-prior", "inf").assert_bad_input("--base-prior")
    with pytest.raises(lmstar.InvalidInputError, match="base_prior"):
        accuracy(expert_dir, base_prior=float("nan"))
    lmstar_cli("accuracy", expert_dir, "--max-samples", "-3").assert_bad_input("--max-samples")
    with pytest.raises(lmstar.InvalidInputError, match="split must be one of"):
        accuracy(expert_dir, split="nope")


def test_the_base_prior_scores_avoids_action_and_the_training_split(expert_dir: Path, local_model: Path) -> None:
    """``base_prior`` adds to the model's log-probability of avoid's action (a huge prior is
    avoid itself); ``--split train`` is the trainer's training maps, disjoint from the test maps."""
    train, test = split_instances(expert_dir, test_fraction=0.3, seed=0)
    local = ExpertSamples(test, seed=0, observation="local", interacting_only=False)
    obs, expert, _, avoid, shortest, inter = local.local_batch(np.arange(len(local)))
    logits = np.asarray(_lmstar.NativeModel(str(local_model)).predict_logits(obs), dtype=np.float64)
    logp = logits - logits.max(1, keepdims=True)
    logp -= np.log(np.exp(logp).sum(1, keepdims=True))
    for prior in (0.5, 2.0):
        r = accuracy(expert_dir, local_model, test_fraction=0.3, base_prior=prior)
        scores = logp.copy()
        scores[np.arange(len(scores)), avoid] += prior
        ok = np.where(legal_actions(obs), scores, -np.inf).argmax(1) == expert
        ok_short = np.where(shortest, scores, -np.inf).argmax(1) == expert
        assert r["base_prior"] == prior
        assert math.isclose(r["model"]["interacting"], float(ok[inter].mean()))
        assert math.isclose(r["model_shortest"]["all"], float(ok_short.mean()))
    huge = accuracy(expert_dir, local_model, test_fraction=0.3, base_prior=1e4)
    assert huge["model"]["correct_all"] == huge["model_shortest"]["correct_all"] == huge["avoid"]["correct_all"]
    assert huge["paired"]["model-avoid"]["diff"] == 0.0
    r = accuracy(expert_dir, local_model, split="train", test_fraction=0.3)
    assert r["split"] == "train" and r["instances"] == len(train)
    assert r["maps"] == len({i.map_index for i in train})
    assert not {i.map_index for i in train} & {i.map_index for i in test}


def test_the_lookahead_label_is_what_the_trainer_learns(expert_dir: Path, local_model: Path, lmstar_cli) -> None:
    """``--label lookahead`` agrees with the trainer's look-ahead targets (``data.label =
    "lookahead"``) instead of the expert's actions: every policy is scored against the targets
    of :meth:`ExpertSamples.targets`, which are what ``batch`` trains on."""
    test = split_instances(expert_dir, test_fraction=0.3, seed=0)[1]
    for horizon in (1, 4):
        ahead = ExpertSamples(test, seed=0, observation="local", interacting_only=False, label="lookahead",
                              horizon=horizon)
        idx = np.arange(len(ahead))
        target = ahead.targets(idx)
        assert np.array_equal(target, ahead.batch(idx)[1])
        obs, expert, optimal, avoid, shortest, inter = ahead.local_batch(idx)
        assert shortest[idx, target].mean() >= shortest[idx, expert].mean()
        run = lmstar_cli("accuracy", expert_dir, "--model", local_model, "--json", "--test-fraction", "0.3",
                         "--label", "lookahead", "--horizon", str(horizon))
        assert run.code == 0, run.err
        r = json.loads(run.out)
        assert (r["label"], r["horizon"]) == ("lookahead", horizon)
        logits = np.asarray(_lmstar.NativeModel(str(local_model)).predict_logits(obs))
        model = np.where(legal_actions(obs), logits, -np.inf).argmax(1)
        for key, chosen in (("model", model), ("phi", optimal), ("avoid", avoid)):
            assert math.isclose(r[key]["all"], float((chosen == target).mean())), key
            assert math.isclose(r[key]["interacting"], float((chosen[inter] == target[inter]).mean())), key
        assert math.isclose(r["expert_shortest"]["all"], float(shortest[idx, target].mean()))
    plain_samples = ExpertSamples(test, seed=0, observation="local", interacting_only=False)
    mixed = np.random.default_rng(0).permutation(len(plain_samples))
    assert np.array_equal(plain_samples.targets(mixed), plain_samples.batch(mixed)[1])
    # Against the expert the targets differ somewhere, or the test would not tell them apart.
    plain = accuracy(expert_dir, local_model, test_fraction=0.3)
    assert plain["label"] == "expert" and plain["phi"]["all"] != r["phi"]["all"]
    lmstar_cli("accuracy", expert_dir, "--label", "optimal").assert_bad_input("--label")
    lmstar_cli("accuracy", expert_dir, "--horizon", "0").assert_bad_input("--horizon")
    with pytest.raises(lmstar.InvalidInputError, match="label"):
        accuracy(expert_dir, label="optimal")
