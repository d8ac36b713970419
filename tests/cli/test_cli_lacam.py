"""`lmstar solve --planner lacam`: output, seed, anytime, and what it refuses."""

from __future__ import annotations

import json

import pytest

import lmstar

MAP, SCEN = "random-32-32-20.map", "random-32-32-20-random-1.scen"


def test_solve_lacam_prints_a_valid_solution_and_writes_it(lmstar_cli, tmp_path):
    out = tmp_path / "r.txt"
    run = lmstar_cli("solve", "-m", MAP, "-i", SCEN, "-N", 200, "--planner", "lacam", "-o", out, cwd=tmp_path)
    assert run.code == 0, run.err
    assert "LaCAM* (first solution, seed 0)" in run.out and "max collision set" not in run.out
    assert "distinct configurations" in run.out
    check = lmstar_cli("validate", out, "-i", SCEN, cwd=tmp_path)
    assert check.code == 0 and "valid" in check.out, check.out + check.err


def test_solve_lacam_json_is_seeded_and_deterministic(lmstar_cli, tmp_path):
    def run(seed: int) -> dict:
        r = lmstar_cli("solve", "-m", MAP, "-i", SCEN, "-N", 150, "--planner", "lacam", "--seed", seed, "--json",
                       cwd=tmp_path)
        assert r.code == 0, r.err
        return json.loads(r.out)

    a, b = run(3), run(3)
    assert a["seed"] == 3 and a["status"] == "solved" and a["paths"] == b["paths"]
    grid, starts, goals = lmstar.load_instance(lmstar.data_path(MAP), lmstar.data_path(SCEN), 150)
    assert lmstar.validate(grid, starts, goals, [[tuple(c) for c in p] for p in a["paths"]])["valid"]


def test_solve_lacam_anytime_lists_improvements(lmstar_cli, tmp_path):
    r = lmstar_cli("solve", "-m", MAP, "-i", SCEN, "-N", 50, "--planner", "lacam", "--anytime", "-t", 1, "--json",
                   cwd=tmp_path)
    assert r.code == 0, r.err
    d = json.loads(r.out)
    assert d["anytime"] and d["improvements"] and d["improvements"][-1][1] == d["sum_of_loss"]


@pytest.mark.parametrize("args, words", [
    (["--policy", "model", "--policy-mode", "bounded"], ["lacam", "bounded"]),
    (["-e", "1.5"], ["lacam", "inflation"]),
    (["--policy", "paths", "--race", "1"], ["race"]),
    (["--seed", "-1"], ["--seed"]),
])
def test_solve_lacam_refuses_what_it_does_not_take(lmstar_cli, tmp_path, args, words):
    lmstar_cli("solve", "-m", MAP, "-i", SCEN, "-N", 5, "--planner", "lacam", *args,
               cwd=tmp_path).assert_bad_input(*words)


def test_solve_lacam_with_the_model_as_pibts_order(lmstar_cli, tmp_path):
    r = lmstar_cli("solve", "-m", MAP, "-i", SCEN, "-N", 60, "--planner", "lacam", "--policy", "model",
                   "--policy-mode", "tie-break", "--json", cwd=tmp_path)
    assert r.code == 0, r.err
    d = json.loads(r.out)
    assert d["status"] == "solved" and d["policy"] == "model" and d["predictions"] > 0
    assert d["options"]["policy_mode"] == "tie-break"


def test_seed_on_an_m_star_planner_is_a_note(lmstar_cli, tmp_path):
    r = lmstar_cli("solve", "-m", MAP, "-i", SCEN, "-N", 5, "--seed", 4, cwd=tmp_path)
    assert r.code == 0 and "lmstar: note: --seed has no effect on the M* family" in r.err
