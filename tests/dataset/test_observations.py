"""The observation builder (docs/architecture.md, "Observations and the expert data"):
hand-computed cases, agreement with the NumPy reference on random instances, bad inputs, and
training samples. All cells are (row, col)."""

from __future__ import annotations

from typing import Tuple

import numpy as np
import pytest

import lmstar
from lmstar import _lmstar
from tests.dataset.obs_reference import SIDE, optimal_actions, reference_observations
from tests.helpers import grid_from_rows

observations = getattr(lmstar, "observations", _lmstar.observations)
ObservationBuilder = _lmstar.ObservationBuilder
SampleBuilder = _lmstar.SampleBuilder

X = -1  # blocked / unreachable in the literal distance grids below

# The 4 x 5 map of the hand-made cases.
MAP = ["...@.",
       ".@.@.",
       ".@...",
       "...@."]
GOALS = [(0, 0), (0, 4), (2, 2)]
POSITIONS = [(3, 4), (3, 0), (0, 1)]
# BFS distances to each goal, worked out by hand.
DIST = [
    [[0, 1, 2, X, 8],
     [1, X, 3, X, 7],
     [2, X, 4, 5, 6],
     [3, 4, 5, X, 7]],  # goal (0, 0), D = 8
    [[8, 7, 6, X, 0],
     [9, X, 5, X, 1],
     [8, X, 4, 3, 2],
     [7, 6, 5, X, 3]],  # goal (0, 4), D = 9
    [[4, 3, 2, X, 4],
     [5, X, 1, X, 3],
     [4, X, 0, 1, 2],
     [3, 2, 1, X, 3]],  # goal (2, 2), D = 5
]
# phi from POSITIONS, 1, 2 and 3 steps ahead (first of up, down, left, right one closer):
AHEAD = [
    [(2, 4), (2, 3), (2, 2)],  # agent 0 from (3, 4): up, left, left
    [(3, 1), (3, 2), (2, 2)],  # agent 1 from (3, 0): right, right, up
    [(0, 2), (1, 2), (2, 2)],  # agent 2 from (0, 1): right, down, down
]


def field(dist, d_max: int) -> np.ndarray:
    """The expected 32 x 32 channel-3 field of a literal distance grid."""
    out = np.ones((SIDE, SIDE))
    for r, row in enumerate(dist):
        for c, d in enumerate(row):
            if d != X:
                out[r, c] = d / (d_max + 1)
    return out


def plane(*cells) -> np.ndarray:
    out = np.zeros((SIDE, SIDE))
    for cell in cells:
        out[cell] = 1.0
    return out


def blocked_plane(rows) -> np.ndarray:
    out = np.ones((SIDE, SIDE))
    for r, row in enumerate(rows):
        for c, ch in enumerate(row):
            if ch == ".":
                out[r, c] = 0.0
    return out


def assert_channels(obs: np.ndarray, expected: dict) -> None:
    assert obs.shape == (10, SIDE, SIDE) and obs.dtype == np.float32
    for ch, want in expected.items():
        np.testing.assert_allclose(obs[ch], want, atol=1e-6, err_msg=f"channel {ch}")


# ---------------------------------------------------------------------------------------------
# Hand-made instances


def test_small_map_three_agents_by_hand():
    grid = grid_from_rows(MAP)
    obs = observations(grid, np.array(POSITIONS), np.array(GOALS))
    assert obs.shape == (3, 10, SIDE, SIDE) and obs.dtype == np.float32
    fields = [field(DIST[0], 8), field(DIST[1], 9), field(DIST[2], 5)]
    spot = {(1, 2): 3 / 9, (0, 4): 8 / 9, (3, 4): 7 / 9, (0, 3): 1.0, (2, 1): 1.0}
    for cell, value in spot.items():  # a few cells of agent 0's field, spelled out
        assert fields[0][cell] == pytest.approx(value)
    for i in range(3):
        others = [j for j in range(3) if j != i]
        assert_channels(obs[i], {
            0: blocked_plane(MAP),
            1: plane(POSITIONS[i]),
            2: plane(GOALS[i]),
            3: fields[i],
            4: plane(*[POSITIONS[j] for j in others]),
            5: plane(*[GOALS[j] for j in others]),
            6: (fields[others[0]] + fields[others[1]]) / 2,
            7: plane(*[AHEAD[j][0] for j in others]),
            8: plane(*[AHEAD[j][1] for j in others]),
            9: plane(*[AHEAD[j][2] for j in others]),  # both reach (2, 2): still 1
        })
    # Channel 6 of agent 0 at (3, 1): agent 1 has 6/10 there, agent 2 has 2/6.
    assert obs[0, 6, 3, 1] == pytest.approx((6 / 10 + 2 / 6) / 2, abs=1e-6)
    assert obs[0, 9, 2, 2] == 1.0
    builder = ObservationBuilder(grid, np.array(GOALS))
    assert builder.optimal_actions(np.array(POSITIONS)).tolist() == [1, 4, 4]  # up, right, right
    np.testing.assert_array_equal(builder.build(np.array(POSITIONS)), obs)


def test_agents_argument_selects_and_orders():
    grid = grid_from_rows(MAP)
    full = observations(grid, np.array(POSITIONS), np.array(GOALS))
    part = observations(grid, np.array(POSITIONS), np.array(GOALS), agents=[2, 0])
    np.testing.assert_array_equal(part, full[[2, 0]])
    assert observations(grid, np.array(POSITIONS), np.array(GOALS), agents=[]).shape == (0, 10, SIDE, SIDE)


def test_tie_break_is_up_down_left_right():
    grid = np.ones((3, 3), dtype=bool)
    # Agent 0 at (2, 2) heading for (0, 0): up and left are both one closer; up wins, twice,
    # then left. Agent 1 at (1, 0) goes down to its goal (2, 0) and stays there.
    positions, goals = np.array([[2, 2], [1, 0]]), np.array([[0, 0], [2, 0]])
    builder = ObservationBuilder(grid, goals)
    assert builder.optimal_actions(positions).tolist() == [1, 2]
    obs = builder.build(positions, agents=[1])[0]
    assert_channels(obs, {7: plane((1, 2)), 8: plane((0, 2)), 9: plane((0, 1))})
    obs = builder.build(positions, agents=[0])[0]
    assert_channels(obs, {7: plane((2, 0)), 8: plane((2, 0)), 9: plane((2, 0))})  # then stays


def test_agents_on_their_goals_stay_in_the_projections():
    grid = grid_from_rows(MAP)
    goals = np.array(GOALS)
    obs = observations(grid, goals, goals)
    for i in range(3):
        others = [GOALS[j] for j in range(3) if j != i]
        assert_channels(obs[i], {1: plane(GOALS[i]), 2: plane(GOALS[i]), 4: plane(*others), 5: plane(*others),
                                 7: plane(*others), 8: plane(*others), 9: plane(*others)})
        assert obs[i, 3][GOALS[i]] == 0.0
    assert ObservationBuilder(grid, goals).optimal_actions(goals).tolist() == [0, 0, 0]


def test_single_agent_has_no_other_agent_channels():
    grid = grid_from_rows(MAP)
    obs = observations(grid, np.array([(3, 4)]), np.array([(0, 0)]))
    assert obs.shape == (1, 10, SIDE, SIDE)
    assert_channels(obs[0], {0: blocked_plane(MAP), 1: plane((3, 4)), 2: plane((0, 0)), 3: field(DIST[0], 8)})
    assert not obs[0, 4:].any()


def test_padding_of_a_small_map():
    grid = np.ones((3, 4), dtype=bool)
    positions, goals = np.array([[0, 0], [2, 3]]), np.array([[2, 3], [0, 0]])
    obs = observations(grid, positions, goals)
    pad = np.ones((SIDE, SIDE), dtype=bool)
    pad[:3, :4] = False
    # Distances on the open 3 x 4 map, to (2, 3) and to (0, 0); D = 5 for both.
    to_23 = [[5, 4, 3, 2], [4, 3, 2, 1], [3, 2, 1, 0]]
    to_00 = [[0, 1, 2, 3], [1, 2, 3, 4], [2, 3, 4, 5]]
    for i, own, other in [(0, to_23, to_00), (1, to_00, to_23)]:
        o = obs[i]
        assert (o[0][pad] == 1).all() and not o[0][~pad].any()
        assert (o[3][pad] == 1).all()
        np.testing.assert_allclose(o[3], field(own, 5), atol=1e-6)
        # Channel 6 is the other agent's channel-3 field: 1 on the padding as well.
        np.testing.assert_allclose(o[6], field(other, 5), atol=1e-6)
        for ch in (1, 2, 4, 5, 7, 8, 9):
            assert not o[ch][pad].any(), f"channel {ch} is set on the padding"
    assert observations(grid, positions[:1], goals[:1])[0, 6].sum() == 0


def test_full_size_map_has_no_padding():
    grid = np.ones((32, 32), dtype=bool)
    obs = observations(grid, np.array([[0, 0]]), np.array([[31, 31]]))[0]
    assert not obs[0].any()
    assert obs[3, 31, 31] == 0.0 and obs[3, 0, 0] == pytest.approx(62 / 63)


@pytest.mark.parametrize("shape", [(33, 32), (32, 33), (40, 5)])
def test_map_larger_than_the_observation_is_an_error(shape):
    grid = np.ones(shape, dtype=bool)
    h, w = shape
    with pytest.raises(lmstar.InvalidInputError, match=rf"{h} x {w}"):
        observations(grid, np.array([[0, 0]]), np.array([[1, 1]]))
    with pytest.raises(lmstar.InvalidInputError, match=rf"{h} x {w}"):
        ObservationBuilder(grid, np.array([[1, 1]]))


def test_unreachable_region_is_one_in_channel_3():
    rows = ["..@..",
            "..@..",
            "..@.."]
    grid = grid_from_rows(rows)
    positions, goals = np.array([[2, 1], [0, 4]]), np.array([[0, 0], [2, 3]])
    obs = observations(grid, positions, goals)
    left = [[0, 1, X, X, X],
            [1, 2, X, X, X],
            [2, 3, X, X, X]]  # goal (0, 0): the right half cannot reach it, D = 3
    right = [[X, X, X, 2, 3],
             [X, X, X, 1, 2],
             [X, X, X, 0, 1]]  # goal (2, 3): D = 3
    np.testing.assert_allclose(obs[0, 3], field(left, 3), atol=1e-6)
    np.testing.assert_allclose(obs[1, 3], field(right, 3), atol=1e-6)
    assert (obs[0, 3, :, 2:5] == 1).all() and (obs[1, 3, :, 0:3] == 1).all()
    np.testing.assert_allclose(obs[0, 6], field(right, 3), atol=1e-6)
    # Agent 1 from (0, 4) (distance 3): down to (1, 4), down to (2, 4) (down comes before
    # left), then left onto its goal (2, 3).
    assert_channels(obs[0], {7: plane((1, 4)), 8: plane((2, 4)), 9: plane((2, 3))})
    # Agent 0 from (2, 1): up (1, 1), then up (0, 1), then left (0, 0).
    assert_channels(obs[1], {7: plane((1, 1)), 8: plane((0, 1)), 9: plane((0, 0))})


def test_members_are_the_other_agents():
    grid = grid_from_rows(MAP)
    builder = ObservationBuilder(grid, np.array(GOALS))
    # Configuration of agents 2 and 0 only (in that order); observe agent 0 (index 1).
    obs = builder.build(np.array([POSITIONS[2], POSITIONS[0]]), agents=[1], members=[2, 0])[0]
    assert_channels(obs, {
        1: plane(POSITIONS[0]), 2: plane(GOALS[0]), 3: field(DIST[0], 8),
        4: plane(POSITIONS[2]), 5: plane(GOALS[2]), 6: field(DIST[2], 5),
        7: plane(AHEAD[2][0]), 8: plane(AHEAD[2][1]), 9: plane(AHEAD[2][2]),
    })
    alone = builder.build(np.array([POSITIONS[1]]), members=[1])[0]
    assert not alone[4:].any() and alone[2, 0, 4] == 1


# ---------------------------------------------------------------------------------------------
# The Rust builder against the NumPy reference


def random_case(seed: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    for attempt in range(50):
        h, w = int(rng.integers(1, 33)), int(rng.integers(1, 33))
        p = float(rng.uniform(0.0, 0.5))
        grid = _lmstar.random_map(h, w, p, seed * 100 + attempt)
        n = int(rng.integers(1, 41))
        while n >= 1:
            try:
                starts, goals = _lmstar.random_instance(grid, n, seed * 100 + attempt)
                return grid, starts, goals
            except lmstar.InvalidInputError:
                n //= 2
    raise AssertionError(f"no instance for seed {seed}")


SEEDS = range(200)


@pytest.mark.parametrize("chunk", range(4))
def test_rust_matches_reference_on_random_instances(chunk):
    for seed in SEEDS[chunk::4]:
        grid, starts, goals = random_case(seed)
        rng = np.random.default_rng(10_000 + seed)
        n = len(goals)
        # Positions: the starts, or the goals, or a mixture, so agents on goals occur too.
        positions = [starts, goals, np.where(rng.random((n, 1)) < 0.5, starts, goals)][seed % 3]
        agents = None if seed % 2 else sorted(rng.choice(n, size=int(rng.integers(1, n + 1)), replace=False).tolist())
        got = observations(grid, positions, goals, agents=agents)
        want = reference_observations(grid, positions, goals, agents=agents)
        np.testing.assert_allclose(got, want, atol=1e-6, err_msg=f"seed {seed}, map {grid.shape}, N {n}")
        builder = ObservationBuilder(grid, goals)
        np.testing.assert_array_equal(builder.optimal_actions(positions), optimal_actions(grid, positions, goals))
        # A sub-configuration of some members, in random order.
        members = rng.permutation(n)[: int(rng.integers(1, n + 1))].tolist()
        sub = positions[members]
        who = rng.permutation(len(members))[: int(rng.integers(0, len(members) + 1))].tolist()
        got = builder.build(sub, agents=who, members=members)
        want = reference_observations(grid, sub, goals, agents=who, members=members)
        np.testing.assert_allclose(got, want, atol=1e-6, err_msg=f"seed {seed}, members {members}, agents {who}")


# ---------------------------------------------------------------------------------------------
# Bad inputs


def invalid(match: str, fn, *args, **kw) -> str:
    with pytest.raises(lmstar.InvalidInputError, match=match) as info:
        fn(*args, **kw)
    assert isinstance(info.value, ValueError)
    return str(info.value)


GRID = grid_from_rows(MAP)
P, G = np.array(POSITIONS), np.array(GOALS)


@pytest.mark.parametrize("positions", [np.zeros((3, 3), dtype=np.int64), np.zeros(3, dtype=np.int64),
                                       np.zeros((3, 2, 1), dtype=np.int64), np.zeros((3, 2)), "abc"])
def test_positions_of_the_wrong_shape_or_type(positions):
    invalid("positions", observations, GRID, positions, G)
    invalid("positions", ObservationBuilder(GRID, G).build, positions)


@pytest.mark.parametrize("goals", [np.zeros((3, 3), dtype=np.int64), np.zeros(3, dtype=np.int64), np.zeros((3, 2))])
def test_goals_of_the_wrong_shape_or_type(goals):
    invalid("goals", observations, GRID, P, goals)
    invalid("goals", ObservationBuilder, GRID, goals)


def test_numbers_of_positions_and_goals_disagree():
    invalid("positions", observations, GRID, P[:2], G)
    invalid("positions", ObservationBuilder(GRID, G).build, P[:2])
    invalid("positions", ObservationBuilder(GRID, G).build, P, members=[0, 1])
    invalid("positions", ObservationBuilder(GRID, G).optimal_actions, P[:2])


@pytest.mark.parametrize("cell", [(1, 1), (0, 3)])
def test_blocked_cells(cell):
    msg = invalid("positions", observations, GRID, np.array([cell, (3, 0), (0, 1)]), G)
    assert "blocked" in msg
    msg = invalid("goals", observations, GRID, P, np.array([(0, 0), cell, (2, 2)]))
    assert "blocked" in msg
    invalid("positions.*blocked", ObservationBuilder(GRID, G).optimal_actions, np.array([cell, (3, 0), (0, 1)]))


@pytest.mark.parametrize("cell", [(-1, 0), (4, 0), (0, 5), (0, -1), (2**40, 0)])
def test_cells_off_the_map(cell):
    msg = invalid("positions", observations, GRID, np.array([cell, (3, 0), (0, 1)]), G)
    assert "outside" in msg
    msg = invalid("goals", ObservationBuilder, GRID, np.array([(0, 0), (0, 4), cell]))
    assert "outside" in msg


@pytest.mark.parametrize("agents", [[3], [-1], [0, 7]])
def test_agents_out_of_range(agents):
    invalid("agents", observations, GRID, P, G, agents=agents)
    invalid("agents", ObservationBuilder(GRID, G).build, P, agents=agents)
    invalid("agents", ObservationBuilder(GRID, G).build, P[:2], agents=[2], members=[0, 1])


def test_agents_not_integers():
    invalid("agents", observations, GRID, P, G, agents=["a"])


def test_members_bad():
    builder = ObservationBuilder(GRID, G)
    invalid("members.*twice", builder.build, P[[0, 0]], members=[1, 1])
    invalid("members", builder.build, P[:1], members=[3])
    invalid("members", builder.build, P[:1], members=[-1])


def test_grid_not_bool():
    invalid("grid", observations, GRID.astype(np.int64), P, G)
    invalid("grid", observations, GRID[0], P, G)


# ---------------------------------------------------------------------------------------------
# Training samples


def joint_path(result) -> np.ndarray:
    """(T + 1, N, 2) time-major joint path, every agent padded to the makespan with its goal."""
    steps = max(len(p) for p in result.paths)
    out = np.zeros((steps, len(result.paths), 2), dtype=np.int64)
    for i, path in enumerate(result.paths):
        cells = list(path) + [path[-1]] * (steps - len(path))
        out[:, i] = np.array(cells)
    return out


def move_label(a, b) -> int:
    return {(0, 0): 0, (-1, 0): 1, (1, 0): 2, (0, -1): 3, (0, 1): 4}[(int(b[0] - a[0]), int(b[1] - a[1]))]


@pytest.fixture(scope="module")
def solved():
    cases = []
    grid = grid_from_rows(MAP)
    cases.append((grid, np.array(POSITIONS), np.array(GOALS)))
    grid = _lmstar.random_map(12, 10, 0.2, 7)
    starts, goals = _lmstar.random_instance(grid, 6, 3)
    cases.append((grid, starts, goals))
    out = []
    for grid, starts, goals in cases:
        result = lmstar.solve(grid, starts, goals, planner="odrmstar", inflation=1.1)
        assert result.status == "solved"
        out.append((grid, goals, joint_path(result)))
    return out


def test_samples_match_the_paths_and_the_builder(solved):
    sb = SampleBuilder(capacity=1)  # a cache of one forces rebuilding the tables
    for k, (grid, goals, paths) in enumerate(solved):
        assert sb.add(grid, goals, paths) == k
    assert len(sb) == len(solved)
    inst, ts, ags = [], [], []
    for k, (_, goals, paths) in enumerate(solved):
        for t in range(paths.shape[0] - 1):
            for a in range(len(goals)):
                inst.append(k), ts.append(t), ags.append(a)
    order = np.random.default_rng(0).permutation(len(inst))
    inst, ts, ags = (np.array(v, dtype=np.int64)[order] for v in (inst, ts, ags))
    obs, expert, optimal = sb.fill(inst, ts, ags)
    assert obs.shape == (len(inst), 10, SIDE, SIDE) and obs.dtype == np.float32
    assert expert.dtype == np.int64 and optimal.dtype == np.int64
    builders = [ObservationBuilder(g, goals) for g, goals, _ in solved]
    for b, (k, t, a) in enumerate(zip(inst, ts, ags)):
        grid, goals, paths = solved[k]
        assert expert[b] == move_label(paths[t, a], paths[t + 1, a])
        assert optimal[b] == builders[k].optimal_actions(paths[t])[a]
        np.testing.assert_array_equal(obs[b], observations(grid, paths[t], goals, agents=[a])[0])
    # And the expert really moved: not every label is a wait.
    assert (expert != 0).any()


def test_sample_indices_out_of_range(solved):
    sb = SampleBuilder()
    grid, goals, paths = solved[0]
    sb.add(grid, goals, paths)
    last = paths.shape[0] - 1
    one = lambda v: np.array([v], dtype=np.int64)  # noqa: E731
    obs, _, _ = sb.fill(one(0), one(last - 1), one(0))
    assert obs.shape == (1, 10, SIDE, SIDE)
    invalid("t = ", sb.fill, one(0), one(last), one(0))  # the last step has no label
    invalid("agent", sb.fill, one(0), one(0), one(len(goals)))
    invalid("instance", sb.fill, one(1), one(0), one(0))
    invalid("t", sb.fill, one(0), one(-1), one(0))
    invalid("one entry per sample", sb.fill, one(0), np.array([0, 0], dtype=np.int64), one(0))


def test_bad_paths_are_rejected(solved):
    grid, goals, paths = solved[0]
    sb = SampleBuilder()
    jump = paths.copy()
    jump[1:, 0] = paths[-1, 0]  # agent 0 jumps from its start to its goal
    invalid("legal move", sb.add, grid, goals, jump)
    invalid("goal", sb.add, grid, goals, paths[:2])  # ends before the goals
    invalid("paths", sb.add, grid, goals, paths[:, :2])
    blocked = paths.copy()
    blocked[0, 0] = (1, 1)
    invalid("free cell", sb.add, grid, goals, blocked)
    off = paths.copy()
    off[0, 0] = (9, 9)
    invalid("outside", sb.add, grid, goals, off)
    invalid("steps", sb.add, grid, goals, paths[-1:])
    wrap = np.array([[[0, 4]], [[1, 0]], [[0, 0]]], dtype=np.int64)  # (0, 4) -> (1, 0) is +1 dense
    invalid("legal move", sb.add, np.ones((2, 5), dtype=bool), np.array([[0, 0]]), wrap)
    assert len(sb) == 0
