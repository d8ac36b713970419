"""MovingAI .map/.scen and result.txt through the Python API, and the shipped data."""

from __future__ import annotations

import errno

import numpy as np
import pytest

import lmstar
from tests.helpers import assert_valid, grid_from_rows

SHIPPED_MAPS = ["maze-32-32-2", "maze-32-32-4", "random-32-32-20", "room-32-32-4"]
LARGER_MAPS = {"empty-32-32": (32, 32), "empty-48-48": (48, 48), "random-32-32-10": (32, 32),
               "random-64-64-10": (64, 64), "room-64-64-8": (64, 64), "warehouse-10-20-10-2-1": (63, 161)}


def test_the_shipped_maps_and_scenarios_are_in_the_package():
    assert lmstar.shipped_maps() == sorted(SHIPPED_MAPS + list(LARGER_MAPS))
    for name, shape in LARGER_MAPS.items():
        assert lmstar.read_map(lmstar.data_path(name + ".map")).shape == shape
        scens = lmstar.shipped_scenarios(name)
        assert scens and all(("-generated-" in s) != (name == "random-32-32-10") for s in scens)
    assert lmstar.shipped_scenarios("random-32-32-20") == ["random-32-32-20-random-1.scen"]
    assert len(lmstar.shipped_scenarios("room-32-32-4.map")) == 5
    assert (lmstar.data_path("random-32-32-20").parent / "README.md").is_file()
    for name in SHIPPED_MAPS:
        grid = lmstar.read_map(lmstar.data_path(name + ".map"))
        assert grid.shape == (32, 32) and grid.dtype == np.bool_
        assert 0 < grid.sum() < 32 * 32


def test_an_unknown_shipped_file_is_an_io_error():
    with pytest.raises(lmstar.LmstarIOError, match="random-32-32-20") as info:
        lmstar.data_path("nowhere-8-8.map")
    assert info.value.errno == errno.ENOENT and isinstance(info.value, OSError)


def test_a_missing_file_is_an_os_error(tmp_path):
    missing = tmp_path / "missing.map"
    with pytest.raises(lmstar.LmstarIOError) as info:
        lmstar.read_map(missing)
    assert isinstance(info.value, OSError) and info.value.errno == errno.ENOENT
    assert info.value.filename == str(missing)


def test_scenarios_are_read_as_x_col_y_row_with_crlf():
    path = lmstar.data_path("random-32-32-20-random-1.scen")
    assert b"\r\n" in path.read_bytes()  # shipped as published, with CRLF line ends
    entries = lmstar.read_scen(path)
    assert len(entries) >= 60
    first = entries[0]
    # "7  random-32-32-20.map  32  32  5  16  31  24  31.31370850": x=5, y=16 -> (row 16, col 5)
    assert first == {"bucket": 7, "map": "random-32-32-20.map", "width": 32, "height": 32,
                     "start": (16, 5), "goal": (24, 31), "optimal_length": pytest.approx(31.3137085)}


def test_load_instance_takes_the_first_n_entries():
    map_path, scen_path = lmstar.data_path("room-32-32-4.map"), lmstar.data_path("room-32-32-4-random-2.scen")
    grid, starts, goals = lmstar.load_instance(map_path, scen_path, 7)
    entries = lmstar.read_scen(scen_path)[:7]
    assert starts.shape == goals.shape == (7, 2) and starts.dtype == np.int64
    assert [tuple(s) for s in starts] == [e["start"] for e in entries]
    assert [tuple(g) for g in goals] == [e["goal"] for e in entries]
    assert all(grid[r, c] for r, c in starts) and np.array_equal(grid, lmstar.read_map(map_path))


def test_load_instance_rejects_too_many_agents():
    with pytest.raises(lmstar.InvalidInputError, match="only"):
        lmstar.load_instance(lmstar.data_path("random-32-32-20.map"),
                             lmstar.data_path("random-32-32-20-random-1.scen"), 100000)
    with pytest.raises(lmstar.InvalidInputError, match=r"n \(the number of agents\)"):
        lmstar.load_instance(lmstar.data_path("random-32-32-20.map"),
                             lmstar.data_path("random-32-32-20-random-1.scen"), 0)


@pytest.fixture
def small_map(tmp_path):
    grid = grid_from_rows(["....", ".@..", "...."])
    path = tmp_path / "small.map"
    lmstar.write_map(path, grid)
    return grid, path


def write_scen_text(tmp_path, lines):
    path = tmp_path / "small.scen"
    path.write_text("version 1\n" + "".join(line + "\n" for line in lines))
    return path


def test_map_round_trip(small_map):
    grid, path = small_map
    assert np.array_equal(lmstar.read_map(path), grid)
    assert np.array_equal(lmstar.parse_map(path.read_text()), grid)
    assert path.read_text().splitlines()[:4] == ["type octile", "height 3", "width 4", "map"]


def test_write_scen_uses_bfs_distances(tmp_path, small_map):
    grid, map_path = small_map
    scen = tmp_path / "out.scen"
    lmstar.write_scen(scen, "small.map", grid, [(0, 0), (2, 3)], [(2, 1), (0, 0)])
    entries = lmstar.read_scen(scen)
    assert [e["optimal_length"] for e in entries] == [3.0, 5.0]
    assert [e["start"] for e in entries] == [(0, 0), (2, 3)]
    assert entries[0]["map"] == "small.map" and (entries[0]["width"], entries[0]["height"]) == (4, 3)
    # x = col, y = row in the file
    assert scen.read_text().splitlines()[2].split("\t")[4:8] == ["3", "2", "0", "0"]
    _, starts, goals = lmstar.load_instance(map_path, scen, 2)
    assert starts.tolist() == [[0, 0], [2, 3]] and goals.tolist() == [[2, 1], [0, 0]]


@pytest.mark.parametrize(
    "lines, line_no, words",
    [
        (["0\tsmall.map\t4\t3\t0\t0\t3\t2\t5", "0\tsmall.map\t4\t3\t1\t1\t0\t2\t3"], 3, "blocked"),
        (["0\tsmall.map\t4\t3\t0\t0\t3\t2\t5", "0\tsmall.map\t4\t3\t1\t0\t3\t2\t4"], 3, "goal"),
        (["0\tsmall.map\t4\t3\t0\t0\t3\t2\t5", "0\tsmall.map\t4\t3\t0\t0\t2\t2\t4"], 3, "start"),
        (["0\tsmall.map\t4\t3\t9\t0\t3\t2\t5"], 2, "outside"),
        (["0\tsmall.map\t8\t8\t0\t0\t3\t2\t5"], 2, "width"),
    ],
)
def test_bad_scenario_entries_name_the_line(tmp_path, small_map, lines, line_no, words):
    _, map_path = small_map
    scen = write_scen_text(tmp_path, lines)
    with pytest.raises(lmstar.InvalidInputError, match=words) as info:
        lmstar.load_instance(map_path, scen, len(lines))
    assert f"{scen}:{line_no}" in str(info.value)


@pytest.mark.parametrize(
    "text",
    [
        "0\tsmall.map\t4\t3\t0\t0\t3\n",  # truncated line
        "0\tsmall.map\t4\t3\tzero\t0\t3\t2\t5\n",  # not a number
        "",  # no version line
    ],
)
def test_corrupt_or_truncated_scenarios(tmp_path, text):
    path = tmp_path / "bad.scen"
    path.write_text(("version 1\n" if text else "") + text)
    with pytest.raises(lmstar.InvalidInputError, match=str(path)):
        lmstar.read_scen(path)


def test_a_malformed_map_file_names_the_file_and_line(tmp_path):
    path = tmp_path / "bad.map"
    path.write_text("type octile\r\nheight 2\r\nwidth 2\r\nmap\r\n..\r\n.#\r\n")
    with pytest.raises(lmstar.InvalidInputError, match=f"{path}:6"):
        lmstar.read_map(path)


def test_result_file_round_trip(tmp_path):
    grid = lmstar.read_map(lmstar.data_path("random-32-32-20.map"))
    _, starts, goals = lmstar.load_instance(lmstar.data_path("random-32-32-20.map"),
                                            lmstar.data_path("random-32-32-20-random-1.scen"), 6)
    r = lmstar.solve(grid, starts, goals)
    assert_valid(grid, starts, goals, r)
    out = tmp_path / "result.txt"
    lmstar.write_result(out, "random-32-32-20.map", grid, starts, goals, r.paths, solver="lmstar-odrmstar",
                        comp_time_ms=r.runtime_s * 1000)
    back = lmstar.read_result(out)
    assert back["map_file"] == "random-32-32-20.map" and back["agents"] == 6 and back["solved"]
    assert (back["soc"], back["sum_of_loss"], back["makespan"], back["soc_lb"]) == (
        r.soc, r.sum_of_loss, r.makespan, r.soc_lb)
    assert np.array_equal(back["starts"], starts) and np.array_equal(back["goals"], goals)
    # paths come back padded to the makespan (agents stay on their goals)
    assert all(p[: len(q)] == q and set(p[len(q):]) <= {q[-1]} for p, q in zip(back["paths"], r.paths))
    assert lmstar.validate(grid, back["starts"], back["goals"], back["paths"])["valid"]
    # the file is (x,y) = (col,row)
    text = out.read_text()
    r0, c0 = (int(v) for v in starts[0])
    assert f"starts=({c0},{r0})," in text and "\nsolution=\n0:" in text


def test_an_unsolved_result_has_no_paths(tmp_path, open_grid):
    out = tmp_path / "result.txt"
    lmstar.write_result(out, "x.map", open_grid, [(0, 0)], [(1, 1)], [])
    back = lmstar.read_result(out)
    assert back["solved"] is False and back["paths"] == [] and back["soc_lb"] == 2


def test_write_result_checks_its_paths(tmp_path, open_grid):
    out = tmp_path / "result.txt"
    with pytest.raises(lmstar.InvalidInputError, match="paths"):
        lmstar.write_result(out, "x.map", open_grid, [(0, 0)], [(1, 1)], [[(0, 0)], [(1, 1)]])
    with pytest.raises(lmstar.InvalidInputError, match="outside"):
        lmstar.write_result(out, "x.map", open_grid, [(0, 0)], [(1, 1)], [[(0, 0), (9, 9)]])
    with pytest.raises(lmstar.InvalidInputError, match="empty"):
        lmstar.write_result(out, "x.map", open_grid, [(0, 0)], [(1, 1)], [[]])
    assert not out.exists()


def test_a_corrupt_result_file_names_the_line(tmp_path):
    path = tmp_path / "result.txt"
    path.write_text("agents=1\nmap_file=x.map\nsolver=s\nsolved=maybe\n")
    with pytest.raises(lmstar.InvalidInputError, match=f"{path}:4"):
        lmstar.read_result(path)


def test_random_maps_and_instances_are_seeded():
    a = lmstar.random_map(16, 12, 0.3, 7)
    assert a.shape == (16, 12) and a.dtype == np.bool_
    assert np.array_equal(a, lmstar.random_map(16, 12, 0.3, 7))
    assert not np.array_equal(a, lmstar.random_map(16, 12, 0.3, 8))
    exact = lmstar.random_map(10, 10, 0.25, 3, exact=True)
    assert (~exact).sum() == 25
    starts, goals = lmstar.random_instance(a, 10, 1)
    s2, g2 = lmstar.random_instance(a, 10, 1)
    assert np.array_equal(starts, s2) and np.array_equal(goals, g2)
    assert len({tuple(s) for s in starts}) == 10 and len({tuple(g) for g in goals}) == 10
    r = lmstar.solve(a, starts, goals, time_limit=20)
    if r.solved:
        assert_valid(a, starts, goals, r)
    else:
        assert r.status in {"timeout", "node_limit"}


def test_write_result_takes_a_solve_result(tmp_path, shipped_random):
    grid, starts, goals = lmstar.load_instance(*shipped_random, 4)
    r = lmstar.solve(grid, starts, goals)
    out = tmp_path / "r.txt"
    lmstar.write_result(out, "random-32-32-20.map", grid, starts, goals, r)
    back = lmstar.read_result(out)
    assert back["solver"] == "lmstar-odrmstar" and back["soc"] == r.soc
    assert [list(map(tuple, p)) for p in back["paths"]] == [list(p) for p in r.paths]


def test_repr_of_a_result_is_one_short_line(shipped_random):
    grid, starts, goals = lmstar.load_instance(*shipped_random, 10)
    r = lmstar.solve(grid, starts, goals)
    text = repr(r)
    assert "\n" not in text and len(text) < 300 and "paths" not in text
    assert f"soc={r.soc}" in text and "status='solved'" in text and "agents=10" in text


def test_an_infinite_time_limit_is_no_limit(open_grid):
    assert lmstar.solve(open_grid, [(0, 0)], [(4, 4)], time_limit=float("inf")).status == "solved"


def test_load_instance_checks_the_scenarios_map(tmp_path, small_map):
    grid, map_path = small_map
    scen = tmp_path / "other.scen"
    lmstar.write_scen(scen, "b.map", grid, [(0, 0)], [(2, 1)])
    with pytest.raises(lmstar.InvalidInputError, match=r"scenario other.scen is for map 'b.map', not 'small.map'"):
        lmstar.load_instance(map_path, scen, 1)
    _, starts, _ = lmstar.load_instance(map_path, scen, 1, check_map=False)
    assert starts.tolist() == [[0, 0]]
    # a map named with a folder in the scenario: its file name counts
    lmstar.write_scen(scen, "maps/small.map", grid, [(0, 0)], [(2, 1)])
    assert lmstar.load_instance(map_path, scen, 1)[1].tolist() == [[0, 0]]
    # case-sensitive
    lmstar.write_scen(scen, "Small.map", grid, [(0, 0)], [(2, 1)])
    with pytest.raises(lmstar.InvalidInputError, match="'Small.map'"):
        lmstar.load_instance(map_path, scen, 1)


def test_every_shipped_scenario_names_its_map():
    folder = lmstar.data_path("random-32-32-20.map").parent
    scens = sorted(folder.glob("*.scen"))
    assert scens
    for scen in scens:
        name = lmstar.read_scen(scen)[0]["map"]
        lmstar.load_instance(folder / name, scen, 1)


def test_zero_agents_is_a_clear_error(open_grid):
    with pytest.raises(lmstar.InvalidInputError, match="at least one agent") as info:
        lmstar.load_instance(lmstar.data_path("random-32-32-20.map"),
                             lmstar.data_path("random-32-32-20-random-1.scen"), 0)
    assert "9223372036854775807" not in str(info.value)
    with pytest.raises(lmstar.InvalidInputError, match=r"n \(the number of agents\) is 0: an instance needs"):
        lmstar.random_instance(open_grid, 0, 1)
    for empty in ([], np.zeros((0, 2), dtype=np.int64)):
        with pytest.raises(lmstar.InvalidInputError, match="at least one agent") as info:
            lmstar.solve(open_grid, empty, empty)
        assert "9223372036854775807" not in str(info.value)


def test_a_minimal_lacam_result_reads(tmp_path):
    path = tmp_path / "result.txt"
    path.write_text("agents=2\nsolution=\n0:(0,0),(1,1),\n1:(1,0),(1,1),\n")
    back = lmstar.read_result(path)
    assert back["agents"] == 2 and back["solved"] is True
    for key in ("map_file", "solver", "soc", "soc_lb", "makespan", "sum_of_loss", "comp_time_ms"):
        assert back[key] is None, key
    assert back["starts"].tolist() == [[0, 0], [1, 1]] and back["goals"].tolist() == [[0, 1], [1, 1]]
    assert back["paths"] == [[(0, 0), (0, 1)], [(1, 1), (1, 1)]]


def test_a_result_without_agents_names_the_file_without_line_zero(tmp_path):
    path = tmp_path / "result.txt"
    path.write_text("solution=\n")
    with pytest.raises(lmstar.InvalidInputError, match="missing 'agents='") as info:
        lmstar.read_result(path)
    assert str(info.value) == f"{path}: missing 'agents=' line"


def test_error_messages_have_no_redundant_prefix(open_grid):
    with pytest.raises(lmstar.InvalidInputError) as info:
        lmstar.solve(open_grid, [(0, 0)], [(1, 1)], planner="astar")
    assert not str(info.value).startswith("invalid argument")
