"""ExpertSamples' local observation kind: shapes, the interacting filter, labels, determinism."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

import lmstar
from tests.helpers import interacting_mask
from lmstar.dataset.samples import ExpertSamples, open_splits, read_solved, sample_indices




def test_local_samples_are_the_interacting_ones_with_agent_centred_observations(expert_dir: Path) -> None:
    instances = read_solved(expert_dir)
    local = ExpertSamples(instances, seed=0, observation="local")
    candidates = sample_indices(instances, 0)
    keep = interacting_mask(instances, candidates, 2)
    assert local.interacting_only and local.candidates == len(candidates)
    assert 0 < len(local) < len(candidates)
    assert np.array_equal(local.samples, candidates[keep])  # exactly the interacting ones, in order
    idx = np.arange(len(local))
    obs, expert, optimal = local.batch(idx)
    assert obs.shape == (len(local), 8, 11, 11) and obs.dtype == np.float32
    full = local.local_batch(idx)
    assert full[5].all() and np.array_equal(full[0], obs)
    # Labels agree with the paper kind's on the same samples, and with labels().
    e2, o2 = local.labels()
    assert np.array_equal(expert, e2) and np.array_equal(optimal, o2)
    for b in range(0, len(local), max(1, len(local) // 50)):
        k, t, a = local.samples[b]
        direct = lmstar._lmstar.local_observations(instances[k].grid, instances[k].paths[t], instances[k].goals,
                                                   agents=[a])
        assert np.array_equal(obs[b], direct[0])


def test_the_radius_and_the_filter_switch(expert_dir: Path) -> None:
    instances = read_solved(expert_dir)
    every = ExpertSamples(instances, seed=0, observation="local", interacting_only=False)
    paper = ExpertSamples(instances, seed=0)
    assert not paper.interacting_only and np.array_equal(every.samples, paper.samples)
    wide = ExpertSamples(instances, seed=0, observation="local", radius=4)
    assert np.array_equal(wide.samples, paper.samples[interacting_mask(instances, paper.samples, 4)])
    assert len(ExpertSamples(instances, seed=0, observation="local")) < len(wide) < len(paper)
    # The paper kind can be filtered too (same rule).
    filtered = ExpertSamples(instances, seed=0, interacting_only=True)
    assert np.array_equal(filtered.samples, ExpertSamples(instances, seed=0, observation="local").samples)
    assert filtered.batch([0])[0].shape == (1, 10, 32, 32)
    with pytest.raises(lmstar.InvalidInputError, match="observation must be one of"):
        ExpertSamples(instances, observation="global")
    with pytest.raises(lmstar.InvalidInputError, match="radius"):
        ExpertSamples(instances, observation="local", radius=-1)
    with pytest.raises(lmstar.InvalidInputError, match="local_batch needs"):
        paper.local_batch([0])
    with pytest.raises(lmstar.InvalidInputError, match="sample indices"):
        every.batch([len(every)])


def test_local_samples_are_deterministic_pickle_and_split_by_map(expert_dir: Path) -> None:
    train, test = open_splits(expert_dir, test_fraction=0.3, seed=4, observation="local")
    again, _ = open_splits(expert_dir, test_fraction=0.3, seed=4, observation="local")
    paper_train, paper_test = open_splits(expert_dir, test_fraction=0.3, seed=4)
    assert np.array_equal(train.samples, again.samples)
    assert {i.map_index for i in train.instances} == {i.map_index for i in paper_train.instances}
    assert {i.map_index for i in test.instances} == {i.map_index for i in paper_test.instances}
    assert test.observation == "local" and len(test) > 0
    idx = np.arange(0, len(train), 7)
    clone = pickle.loads(pickle.dumps(train))
    assert clone._builder is None
    for a, b in zip(train.batch(idx), clone.batch(idx)):
        assert np.array_equal(a, b)


def test_lookahead_labels_are_shortest_moves_clear_of_the_others(expert_dir: Path) -> None:
    instances = read_solved(expert_dir)
    expert_kind = ExpertSamples(instances, seed=0, observation="local")
    ahead = ExpertSamples(instances, seed=0, observation="local", label="lookahead", horizon=3)
    idx = np.arange(len(ahead))
    _, expert, _ = expert_kind.batch(idx)
    _, target, _ = ahead.batch(idx)
    shortest = ahead.local_batch(idx)[4]
    changed = target != expert
    assert changed.any() and changed.mean() < 0.5
    # A changed target is always a shortest move, and it is clear of every other agent's
    # expert path for the next step (a vertex conflict at t + 1 would rule it out).
    assert shortest[changed, target[changed]].all()
    moves = np.array([(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)])
    for b in np.flatnonzero(changed)[:200]:
        k, t, a = ahead.samples[b]
        paths = instances[k].paths
        nxt = paths[t, a] + moves[target[b]]
        others = np.delete(paths[min(t + 1, len(paths) - 1)], a, axis=0)
        assert not (others == nxt).all(axis=1).any()
    with pytest.raises(lmstar.InvalidInputError, match="label"):
        ExpertSamples(instances, seed=0, label="lookahead")  # paper observation
