"""`lmstar data generate`: shards, manifest, resuming after a kill, Ray, corrupt shards, configs."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Dict, List

import numpy as np
import pytest

import lmstar
from tests.helpers import RAY_ENV, ray_head
from lmstar.dataset.generate import GenerateConfig, generate, solve_map
from lmstar.dataset.samples import open_splits
from lmstar.dataset.shards import grid_array, list_shards, paths_array, read_shard


# A node limit and no time limit: the expert's results do not depend on the machine's speed.
SMALL = GenerateConfig(maps=4, agents_min=2, agents_max=9, seed=5, time_limit=None, node_limit=50_000,
                       maps_per_shard=2)
LIMITS = ["--no-time-limit", "--node-limit", "50000"]


def rows_of(directory: Path) -> List[Dict[str, Any]]:
    """Every row of a data set, without the measured runtimes (wall time is not reproducible)."""
    rows = [r for p in list_shards(directory) for r in read_shard(p).drop(["runtime_s"]).to_pylist()]
    return sorted(rows, key=lambda r: (r["map_index"], r["n"]))


@pytest.fixture(scope="module")
def small_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("expert")
    generate(SMALL, out, workers=1, progress=False)
    return out


def test_rows_are_valid_expert_solutions(small_set: Path) -> None:
    rows = rows_of(small_set)
    assert [(r["map_index"], r["n"]) for r in rows] == [(m, n) for m in range(4) for n in range(2, 10)]
    for r in rows:
        grid = grid_array(r["map"], r["height"], r["width"])
        p, expected = lmstar._lmstar.training_map(SMALL.seed, r["map_index"])
        assert r["p"] == p and np.array_equal(grid, expected)
        starts = np.asarray(r["starts"]).reshape(-1, 2)
        goals = np.asarray(r["goals"]).reshape(-1, 2)
        if r["status"] == "skipped":
            assert starts.size == 0 and r["paths"] == []
            continue
        assert starts.shape == (r["n"], 2)
        if r["status"] != "solved":
            continue
        paths = paths_array(r["paths"], r["steps"], r["n"])
        assert np.array_equal(paths[0], starts) and np.array_equal(paths[-1], goals)
        report = lmstar.validate(grid, starts, goals, [paths[:, i].tolist() for i in range(r["n"])])
        assert report["valid"], report["violations"]
        assert report["costs"]["soc"] == r["soc"] and report["costs"]["sum_of_loss"] == r["sum_of_loss"]
        assert r["soc_lb"] <= r["soc"] and r["expanded"] >= 1
    # Seed 5 has a dense map (p = 0.5) whose 9-agent instance the expert proves infeasible.
    statuses = [r["status"] for r in rows]
    assert statuses.count("solved") == 31 and statuses[-1] == "infeasible"


def test_manifest_counts(small_set: Path) -> None:
    m = json.loads((small_set / "manifest.json").read_text())
    assert m["complete"] and m["shards_done"] == 2 == m["shards_total"]
    assert m["totals"] == {"generated": 32, "solved": 31, "unsolved": 1, "skipped": 0}
    assert m["config"]["seed"] == 5
    expected: Dict[str, Dict[str, int]] = {}
    for r in rows_of(small_set):
        c = expected.setdefault(f"{r['n']},{r['p']:.1f}", {"generated": 0, "solved": 0, "unsolved": 0, "skipped": 0})
        kind = {"solved": "solved", "skipped": "skipped"}.get(r["status"], "unsolved")
        c[kind] += 1
        c["generated"] += kind != "skipped"
    assert m["counts_by_n_p"] == expected
    assert m["counts_by_n_p"]["9,0.5"] == {"generated": 2, "solved": 1, "unsolved": 1, "skipped": 0}


def test_failure_skips_the_rest_of_the_map() -> None:
    cfg = GenerateConfig(maps=1, agents_min=2, agents_max=30, seed=5, time_limit=None, node_limit=3)
    rows = solve_map(cfg, 0)
    statuses = [r["status"] for r in rows]
    first = next(i for i, s in enumerate(statuses) if s != "solved")
    assert statuses[first] == "node_limit"
    assert statuses[first + 1:] == ["skipped"] * (len(rows) - first - 1)
    assert all(r["paths"] == [] for r in rows[first:])


def test_parallel_run_equals_sequential(small_set: Path, tmp_path: Path) -> None:
    generate(SMALL, tmp_path, workers=2, progress=False)
    assert rows_of(tmp_path) == rows_of(small_set)


def test_killed_run_resumes_to_the_same_data(small_set: Path, tmp_path: Path) -> None:
    cfg = ["--maps", "10", "--agents", "2:16", "--seed", "5", *LIMITS, "--maps-per-shard", "1", "--workers", "1", "-q"]
    full, killed = tmp_path / "full", tmp_path / "killed"
    cmd = [sys.executable, "-m", "lmstar", "data", "generate", *cfg]
    subprocess.run([*cmd, "--out", str(full)], check=True, capture_output=True, timeout=300)
    proc = subprocess.Popen([*cmd, "--out", str(killed)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while len(list_shards(killed)) < 3 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len(list_shards(killed))
    assert 3 <= done < 10, f"the run was not interrupted midway ({done} shards)"
    before = {p.name: p.read_bytes() for p in list_shards(killed)}
    subprocess.run([*cmd, "--out", str(killed)], check=True, capture_output=True, timeout=300)
    # The finished shards were kept as they were, and the result equals the uninterrupted run.
    assert all((killed / name).read_bytes() == data for name, data in before.items())
    assert rows_of(killed) == rows_of(full)
    assert json.loads((killed / "manifest.json").read_text())["totals"] == \
        json.loads((full / "manifest.json").read_text())["totals"]
    assert not [p.name for p in killed.iterdir() if ".tmp-" in p.name]


def test_a_resumed_run_removes_the_temporary_files_of_a_killed_one(small_set: Path, tmp_path: Path) -> None:
    """A run killed while writing a shard or the manifest leaves a temporary file beside it (the
    killed-run test above hits the manifest's now and then); the next run removes both kinds and
    keeps the finished data."""
    copy = tmp_path / "copy"
    shutil.copytree(small_set, copy)
    before = rows_of(copy)
    (copy / ".manifest.json.tmp-99999").write_text("{")
    (copy / ".shard-00000.parquet.tmp-99999").write_bytes(b"partial")
    generate(SMALL, copy, workers=1, progress=False)
    assert not [p.name for p in copy.iterdir() if ".tmp-" in p.name]
    assert rows_of(copy) == before


def test_rerun_with_other_settings_is_refused(small_set: Path, tmp_path: Path, lmstar_cli) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(small_set, copy)
    r = lmstar_cli("data", "generate", "--out", copy, "--maps", "4", "--agents", "2:9", "--seed", "6", *LIMITS,
                   "--maps-per-shard", "2", "-q")
    r.assert_bad_input("seed", "5", "6")


def test_corrupt_shard_names_the_file_and_loses_nothing(small_set: Path, tmp_path: Path, lmstar_cli) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(small_set, copy)
    shards = list_shards(copy)
    damaged = shards[0]
    data = damaged.read_bytes()
    damaged.write_bytes(data[: len(data) // 2])
    r = lmstar_cli("data", "stats", copy)
    r.assert_bad_input(damaged.name)
    with pytest.raises(lmstar.LmstarIOError, match=damaged.name):
        open_splits(copy, test_fraction=0.5)
    # Resuming does not overwrite or delete anything either.
    (copy / "manifest.json").unlink()
    r = lmstar_cli("data", "generate", "--out", copy, "--maps", "4", "--agents", "2:9", "--seed", "5", *LIMITS,
                   "--maps-per-shard", "2", "-q")
    r.assert_bad_input(damaged.name)
    assert damaged.read_bytes() == data[: len(data) // 2]
    assert read_shard(shards[1]).num_rows == 16


def test_config_file(tmp_path: Path, lmstar_cli) -> None:
    cfg = tmp_path / "gen.toml"
    cfg.write_text('[generate]\nmaps = 2\nagents = "2:4"\nseed = 5\ntime_limit = 10\nmaps_per_shard = 1\n')
    r = lmstar_cli("data", "generate", "--config", cfg, "--out", tmp_path / "d", "-q")
    assert r.code == 0, r.err
    assert "2/2 shards; 6 instances generated, 6 solved" in r.out
    bad = tmp_path / "bad.toml"
    bad.write_text('maps = 2\nagent = "2:4"\n')
    lmstar_cli("data", "generate", "--config", bad, "--out", tmp_path / "e").assert_bad_input("bad.toml", "agent")
    bad.write_text('maps = "two"\n')
    lmstar_cli("data", "generate", "--config", bad, "--out", tmp_path / "e").assert_bad_input("bad.toml", "maps")
    bad.write_text('maps = [\n')
    lmstar_cli("data", "generate", "--config", bad, "--out", tmp_path / "e").assert_bad_input("bad.toml", "TOML")
    lmstar_cli("data", "generate", "--out", tmp_path / "e", "--agents", "5:2").assert_bad_input("LO <= HI")


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("ray") is None, reason="the ray extra is not installed")
def test_ray_cluster_gives_the_same_data(small_set: Path, tmp_path: Path) -> None:
    with ray_head() as address:
        r = subprocess.run([sys.executable, "-m", "lmstar", "data", "generate", "--out", str(tmp_path), "--maps", "4",
                            "--agents", "2:9", "--seed", "5", *LIMITS, "--maps-per-shard", "2", "-q",
                            "--ray", address], env=RAY_ENV, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr[-2000:]
    assert rows_of(tmp_path) == rows_of(small_set)


def test_a_data_set_grows_by_whole_shards(small_set: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(small_set, copy)
    before = {p.name: p.read_bytes() for p in list_shards(copy)}
    bigger = GenerateConfig(**{**SMALL.__dict__, "maps": 6})
    generate(bigger, copy, workers=1, progress=False)
    assert all((copy / name).read_bytes() == data for name, data in before.items())
    fresh = tmp_path / "fresh"
    generate(bigger, fresh, workers=1, progress=False)
    assert rows_of(copy) == rows_of(fresh)
    # A partial last shard cannot grow (its maps would change shard).
    odd = GenerateConfig(**{**SMALL.__dict__, "maps": 3})
    generate(odd, tmp_path / "odd", workers=1, progress=False)
    with pytest.raises(lmstar.InvalidInputError, match="maps = 3"):
        generate(GenerateConfig(**{**SMALL.__dict__, "maps": 5}), tmp_path / "odd", workers=1, progress=False)


def test_maps_from_a_users_files_of_any_size(tmp_path: Path, lmstar_cli) -> None:
    maps = tmp_path / "mine"
    maps.mkdir()
    for name in ("room-64-64-8.map", "empty-48-48.map"):
        shutil.copy(lmstar.data_path(name), maps / name)
    out = tmp_path / "d"
    r = lmstar_cli("data", "generate", "--out", out, "--maps", "2", "--maps-from", maps, "--agents", "2:4",
                   *LIMITS, "--workers", "1", "-q")
    assert r.code == 0, r.err
    rows = rows_of(out)
    # Map m is file m mod 2 of the sorted list: empty-48-48 first, then room-64-64-8.
    assert [(row["map_index"], row["height"], row["width"]) for row in rows if row["n"] == 2] == \
        [(0, 48, 48), (1, 64, 64)]
    assert all(row["status"] == "solved" for row in rows)
    for row in rows:
        grid = grid_array(row["map"], row["height"], row["width"])
        paths = paths_array(row["paths"], row["steps"], row["n"])
        starts, goals = paths[0], paths[-1]
        assert lmstar.validate(grid, starts, goals, [list(map(tuple, paths[:, i])) for i in range(row["n"])])["valid"]
    assert json.loads((out / "manifest.json").read_text())["config"]["maps_from"][0].endswith("empty-48-48.map")
    stats = lmstar_cli("data", "stats", out, "--json")  # maps larger than the paper observation
    assert stats.code == 0, stats.err
    assert json.loads(stats.out)["samples"] > 0
    # Resuming with other maps is refused; a missing folder is one clear error.
    lmstar_cli("data", "generate", "--out", out, "--maps", "2", *LIMITS).assert_bad_input("maps_from")
    lmstar_cli("data", "generate", "--out", tmp_path / "e", "--maps-from", tmp_path / "nothing").assert_bad_input(
        "no such file or folder")


def test_room_and_maze_maps_of_any_size(tmp_path: Path, lmstar_cli) -> None:
    for kind, size in (("room", "40x48"), ("maze", "33")):
        out = tmp_path / kind
        r = lmstar_cli("data", "generate", "--out", out, "--maps", "2", "--map-kind", kind, "--map-size", size,
                       "--agents", "2:4", *LIMITS, "--workers", "1", "-q")
        assert r.code == 0, r.err
        rows = rows_of(out)
        h, _, w = size.partition("x")
        assert {(row["height"], row["width"]) for row in rows} == {(int(h), int(w or h))}
        grids = {}
        for row in rows:
            grid = grid_array(row["map"], row["height"], row["width"])
            grids[row["map_index"]] = grid
            # p is the blocked fraction of a room or maze map
            assert row["p"] == pytest.approx(1.0 - grid.mean(), abs=0.006)
            paths = paths_array(row["paths"], row["steps"], row["n"])
            assert lmstar.validate(grid, paths[0], paths[-1],
                                   [list(map(tuple, paths[:, i])) for i in range(row["n"])])["valid"]
        # the maps are the core generator's, seeded by (seed, map index)
        p, g = lmstar._lmstar.training_map(0, 1, kind, int(h), int(w or h))
        assert np.array_equal(grids[1], g)
        assert json.loads((out / "manifest.json").read_text())["config"]["map_kind"] == kind
    # Another kind in the same folder is refused; bad values are one clear error each.
    lmstar_cli("data", "generate", "--out", tmp_path / "room", "--maps", "2", "--map-kind", "maze",
               "--map-size", "40x48", "--agents", "2:4", *LIMITS).assert_bad_input("map_kind = 'room'")
    lmstar_cli("data", "generate", "--out", tmp_path / "x", "--map-kind", "cave").assert_bad_input("--map-kind")
    lmstar_cli("data", "generate", "--out", tmp_path / "x", "--map-size", "0x9").assert_bad_input("1..4096")
    lmstar_cli("data", "generate", "--out", tmp_path / "x", "--map-kind", "room", "--maps-from",
               lmstar.data_path("empty-48-48.map"), *LIMITS).assert_bad_input("maps_from")
    with pytest.raises(lmstar.InvalidInputError, match="map kind"):
        lmstar._lmstar.training_map(0, 0, "cave")
    # The default kind and size are the paper's random 32 x 32 maps.
    p0, g0 = lmstar._lmstar.training_map(3, 7)
    assert g0.shape == (32, 32) and p0 in (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
    assert np.array_equal(lmstar._lmstar.training_map(3, 7, "random", 32, 32)[1], g0)


def test_a_data_set_from_before_map_kinds_resumes(small_set: Path, tmp_path: Path) -> None:
    out = tmp_path / "old"
    shutil.copytree(small_set, out)
    manifest = json.loads((out / "manifest.json").read_text())
    for key in ("map_kind", "map_height", "map_width"):
        del manifest["config"][key]
    (out / "manifest.json").write_text(json.dumps(manifest))
    before = rows_of(out)
    generate(SMALL, out, workers=1, progress=False)
    assert rows_of(out) == before


def test_training_splits_over_several_folders(small_set: Path, tmp_path: Path) -> None:
    rooms = tmp_path / "rooms"
    generate(GenerateConfig(**{**SMALL.__dict__, "map_kind": "room"}), rooms, workers=1, progress=False)
    tr_a, te_a = open_splits(small_set, test_fraction=0.5, seed=0)
    tr_b, te_b = open_splits(rooms, test_fraction=0.5, seed=0)
    tr, te = open_splits([small_set, rooms], test_fraction=0.5, seed=0)
    assert (len(tr), len(te)) == (len(tr_a) + len(tr_b), len(te_a) + len(te_b))
    idx = np.arange(len(tr_a))
    assert np.array_equal(tr.batch(idx)[1], tr_a.batch(idx)[1])


def test_an_avoid_expert_keeps_the_costs_and_changes_the_ties(small_set: Path, tmp_path: Path, lmstar_cli) -> None:
    out = tmp_path / "avoid"
    r = lmstar_cli("data", "generate", "--out", out, "--maps", "4", "--agents", "2:9", "--seed", "5", *LIMITS,
                   "--maps-per-shard", "2", "--expert-policy", "avoid", "-q")
    assert r.code == 0, r.err
    assert json.loads((out / "manifest.json").read_text())["config"]["expert_policy"] == "avoid"
    phi, avoid = rows_of(small_set), rows_of(out)
    assert [(a["map_index"], a["n"], a["status"]) for a in avoid] == \
        [(p["map_index"], p["n"], p["status"]) for p in phi]
    differs = 0
    for a, p in zip(avoid, phi):
        if a["status"] != "solved":
            continue
        grid = grid_array(a["map"], a["height"], a["width"])
        starts, goals = np.asarray(a["starts"]).reshape(-1, 2), np.asarray(a["goals"]).reshape(-1, 2)
        paths = paths_array(a["paths"], a["steps"], a["n"])
        assert lmstar.validate(grid, starts, goals, [paths[:, i].tolist() for i in range(a["n"])])["valid"]
        # Both experts are within eps = 1.1 of the same optimum, so within 1.1 of each other.
        assert a["soc_lb"] == p["soc_lb"]
        assert a["sum_of_loss"] <= 1.1 * p["sum_of_loss"] and p["sum_of_loss"] <= 1.1 * a["sum_of_loss"]
        differs += a["paths"] != p["paths"]
    assert differs > 0, "the avoid expert should break some ties differently"
    # The expert's policy is part of the data set's identity: resuming with the other is refused.
    r = lmstar_cli("data", "generate", "--out", out, "--maps", "4", "--agents", "2:9", "--seed", "5", *LIMITS,
                   "--maps-per-shard", "2", "-q")
    r.assert_bad_input("expert_policy", "avoid", "optimal")
    with pytest.raises(lmstar.InvalidInputError, match="expert_policy"):
        replace(SMALL, expert_policy="model").validate()
