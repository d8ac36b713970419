"""The training samples, the split by map, DataLoader workers, `data stats` and `data testsets`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import lmstar
from lmstar.dataset.generate import GenerateConfig, generate
from lmstar.dataset.samples import AGENT_FRACTION, STEP_FRACTION, ExpertSamples, open_splits, read_solved, split_maps


CFG = GenerateConfig(maps=6, agents_min=2, agents_max=12, seed=11, time_limit=None, node_limit=50_000,
                     maps_per_shard=3)
MOVES = {(0, 0): 0, (-1, 0): 1, (1, 0): 2, (0, -1): 3, (0, 1): 4}


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("expert")
    generate(CFG, out, workers=1, progress=False)
    return out


def test_every_solved_instance_contributes_the_30_30_samples(data_dir: Path) -> None:
    instances = read_solved(data_dir)
    samples = ExpertSamples(instances, seed=0)
    per_instance = np.bincount(samples.samples[:, 0], minlength=len(instances))
    for k, inst in enumerate(instances):
        transitions, n = inst.paths.shape[0] - 1, inst.num_agents
        expected = max(1, round(STEP_FRACTION * transitions)) * max(1, round(AGENT_FRACTION * n))
        assert per_instance[k] == expected
        rows = samples.samples[samples.samples[:, 0] == k]
        assert len({(t, a) for _, t, a in rows}) == len(rows)  # no duplicates
        assert rows[:, 1].max() < transitions and rows[:, 2].max() < n


def test_labels_are_the_expert_moves_and_obs_match_the_configuration(data_dir: Path) -> None:
    instances = read_solved(data_dir)
    samples = ExpertSamples(instances, seed=0)
    idx = np.arange(0, len(samples), max(1, len(samples) // 300))
    obs, expert, optimal = samples.batch(idx)
    assert obs.shape == (len(idx), 10, 32, 32) and obs.dtype == np.float32
    for b, (k, t, a) in enumerate(samples.samples[idx]):
        inst = instances[k]
        move = tuple(int(v) for v in inst.paths[t + 1, a] - inst.paths[t, a])
        assert expert[b] == MOVES[move]
        builder = lmstar.ObservationBuilder(inst.grid, inst.goals)
        assert optimal[b] == builder.optimal_actions(inst.paths[t])[a]
        direct = lmstar.observations(inst.grid, inst.paths[t], inst.goals, agents=[a])
        assert np.array_equal(obs[b], direct[0])
    e2, o2 = samples.labels()
    assert np.array_equal(e2[idx], expert) and np.array_equal(o2[idx], optimal)


def test_samples_are_deterministic_and_depend_on_the_seed(data_dir: Path) -> None:
    a = ExpertSamples(read_solved(data_dir), seed=0).samples
    b = ExpertSamples(list(reversed(read_solved(data_dir))), seed=0).samples
    # The draw depends on (seed, map, N), not on the order instances are read in.
    key = lambda s, inst: sorted((inst[k].map_index, inst[k].num_agents, t, ag) for k, t, ag in s)  # noqa: E731
    assert key(a, read_solved(data_dir)) == key(b, list(reversed(read_solved(data_dir))))
    assert not np.array_equal(a, ExpertSamples(read_solved(data_dir), seed=1).samples)


def test_the_split_is_by_map(data_dir: Path) -> None:
    train, test = open_splits(data_dir, test_fraction=0.3, seed=4)
    train_maps = {i.map_index for i in train.instances}
    test_maps = {i.map_index for i in test.instances}
    assert train_maps and test_maps and not train_maps & test_maps
    assert split_maps(range(6), 0.3, 4) == split_maps(range(6), 0.3, 4)
    with pytest.raises(lmstar.InvalidInputError, match="at least 2 maps"):
        split_maps([3], 0.5, 0)
    with pytest.raises(lmstar.InvalidInputError, match="test_fraction"):
        split_maps(range(4), 1.5, 0)


def test_dataloader_workers_give_the_same_batches(data_dir: Path) -> None:
    torch = pytest.importorskip("torch")
    from lmstar.train.data import SourceBatches

    train, _ = open_splits(data_dir, test_fraction=0.3, seed=4)
    batches = [np.arange(i, i + 16) for i in range(0, 64, 16)]
    ds = SourceBatches(train)
    direct = [ds[b] for b in batches]
    loader = torch.utils.data.DataLoader(ds, sampler=batches, batch_size=None, num_workers=2)
    for (o1, e1, p1), (o2, e2, p2) in zip(direct, loader):
        assert torch.equal(o1, o2) and torch.equal(e1, e2) and torch.equal(p1, p2)


def test_data_stats(data_dir: Path, tmp_path: Path, lmstar_cli) -> None:
    fig = tmp_path / "solved.png"
    r = lmstar_cli("data", "stats", data_dir, "--json", "--plot", fig)
    assert r.code == 0, r.err
    s = json.loads(r.out)
    rows = [r for p in sorted(data_dir.glob("shard-*.parquet"))
            for r in lmstar.dataset.shards.read_shard(p, columns=["n", "p", "status"]).to_pylist()]
    assert s["instances"] == len(rows) == 6 * 11
    assert s["status"]["solved"] == sum(r["status"] == "solved" for r in rows)
    assert s["samples"] == len(ExpertSamples(read_solved(data_dir)))
    assert sum(s["actions"].values()) == s["samples"]
    assert sum(int(v) for by_n in s["solved_by_p_n"].values() for v in by_n.values()) == s["status"]["solved"]
    assert 0.5 < s["optimal_policy_agreement"] <= 1.0
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = lmstar_cli("data", "stats", data_dir)
    assert text.code == 0 and "samples" in text.out and "optimal policy" in text.out
    lmstar_cli("data", "stats", tmp_path / "nothing").assert_bad_input("nothing")


def test_data_testsets(tmp_path: Path, lmstar_cli) -> None:
    r = lmstar_cli("data", "testsets", "--out", tmp_path / "ts", "--maps", 2, "--seed", 11, "-q")
    assert r.code == 0, r.err
    for kind in ("seen", "unseen"):
        for m in range(2):
            map_path = tmp_path / "ts" / kind / f"{kind}-{m:03d}.map"
            scen_path = map_path.with_suffix(".scen")
            grid, starts, goals = lmstar.load_instance(map_path, scen_path, 60)
            assert grid.shape == (32, 32) and len(starts) == 60
            if kind == "seen":  # the training maps of the data set with this seed, new instances
                assert np.array_equal(grid, lmstar._lmstar.training_map(11, m)[1])
            else:
                assert (~grid).sum() == 205  # exactly 20 % blocked
    summary = json.loads((tmp_path / "ts" / "testsets.json").read_text())
    assert summary["seed"] == 11 and summary["unseen"] == {"unseen-000": 60, "unseen-001": 60}
    again = lmstar_cli("data", "testsets", "--out", tmp_path / "ts2", "--maps", 2, "--seed", 11, "-q")
    assert again.code == 0
    assert (tmp_path / "ts" / "seen" / "seen-001.scen").read_text() == \
        (tmp_path / "ts2" / "seen" / "seen-001.scen").read_text()
    lmstar_cli("data", "testsets", "--out", tmp_path / "x", "--sets", "seen,bogus").assert_bad_input("bogus")


def test_generate_takes_an_expansion_and_a_memory_limit(tmp_path, lmstar_cli):
    from lmstar.dataset.generate import GenerateConfig, solve_map

    GenerateConfig(time_limit=None, expansion_limit=1000).validate()  # a limit of its own
    with pytest.raises(lmstar.InvalidInputError, match="expansion_limit"):
        GenerateConfig(time_limit=None).validate()
    with pytest.raises(lmstar.InvalidInputError, match="memory_limit"):
        GenerateConfig(memory_limit=-1).validate()
    cfg = GenerateConfig(maps=1, agents_min=30, agents_max=31, time_limit=None, expansion_limit=300, memory_limit=0,
                         planner="odmstar", inflation=1.0)
    rows = solve_map(cfg, 0)
    assert rows[0]["status"] == "expansion_limit" and rows[0]["expanded"] == 300 and rows[1]["status"] == "skipped"
    help_text = " ".join(lmstar_cli("data", "generate", "--help").out.split())
    assert "--expansion-limit" in help_text and "--memory-limit SIZE" in help_text
