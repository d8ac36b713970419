"""Evaluation configs and test sets: parsing, validation, and clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest

import lmstar
from lmstar import PolicyOptions
from lmstar.planner import MSTAR_PLANNERS
from lmstar.eval import load_config, sweep_instances
from lmstar.eval.instances import resolve_test_set

from .conftest import tiny_config

ROOT = Path(__file__).resolve().parents[2]


def test_the_paper_profile_is_the_papers_protocol():
    c = load_config(ROOT / "configs/eval/paper.toml")
    assert c.time_limit == 300.0
    assert c.eps == (1.0, 1.1, 10.0)
    assert c.agents == tuple(range(5, 61, 5))
    assert [t.name for t in c.test_sets] == ["seen", "unseen", "movingai"]
    optimal = [p.planner for p in c.planners if p.policy == "optimal"]
    learned = [p.planner for p in c.planners if p.policy == "model"]
    assert optimal == list(MSTAR_PLANNERS) and learned == list(MSTAR_PLANNERS)
    assert "lmstar" in [p.label for p in c.planners]


@pytest.mark.parametrize("path", sorted((ROOT / "configs" / "eval").glob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_eval_config_parses_and_names_files_that_exist(path):
    """Files under runs/ and data/ are what a user makes first (each config's comment says how);
    every other model or test set a config names is in the repository."""
    c = load_config(path)
    assert c.planners and c.test_sets
    made_first = ("runs/", "data/")
    for spec in c.planners:
        if spec.model is not None and not spec.model.startswith(made_first):
            assert (ROOT / spec.model).is_file(), f"{path.name}: {spec.model}"
    for t in c.test_sets:
        if t.source != "movingai" and not t.source.startswith(made_first):
            assert (ROOT / t.source).exists(), f"{path.name}: test set {t.name}: {t.source}"


def test_the_quick_profile_is_the_m_star_family_and_lm_star_on_the_shipped_maps():
    c = load_config(ROOT / "configs/eval/quick.toml")
    assert [p.planner for p in c.planners if p.policy == "optimal"] == list(MSTAR_PLANNERS)
    assert [(p.planner, p.label) for p in c.planners if p.policy == "model"] == \
        [("mstar", "lmstar"), ("odrmstar", "lm-odrmstar")]
    assert [t.source for t in c.test_sets] == ["movingai"]
    assert len(sweep_instances(c)) > 50


def test_planner_specs_and_labels():
    c = tiny_config(planners=["lmstar", {"planner": "odrmstar", "policy": "model", "model": "m/small.onnx"},
                              {"planner": "rmstar", "policy": "model"}, {"planner": "mstar", "label": "base"}])
    assert [(p.planner, p.policy, p.model, p.label) for p in c.planners] == [
        ("odrmstar", "model", None, "lm-odrmstar"),  # "lmstar" is LM*(ODrM*)
        ("odrmstar", "model", "m/small.onnx", "lm-odrmstar[small]"),
        ("rmstar", "model", None, "lm-rmstar"),
        ("mstar", "optimal", None, "base"),
    ]
    # model= is passed through only when set
    assert c.planners[0].solve_kwargs() == {"planner": "odrmstar", "policy": "model"}
    (m,) = tiny_config(planners=[{"planner": "mstar", "policy": "model"}]).planners
    assert (m.label, m.solve_kwargs()) == ("lmstar", {"planner": "mstar", "policy": "model"})  # LM* in M*
    assert c.planners[1].solve_kwargs()["model"] == "m/small.onnx"


@pytest.mark.parametrize("overrides, words", [
    ({"time_limt": 3}, ["time_limt: ", "unknown key"]),
    ({"time_limit": "10"}, ["time_limit: ", "must be a number"]),
    ({"time_limit": 0}, ["time_limit: ", "> 0"]),
    ({"time_limit": float("nan")}, ["time_limit: ", "must be a finite number, got nan"]),
    ({"eps": [1.1, float("inf")]}, ["eps: ", "must be a finite number, got inf"]),
    ({"planners": [{"planner": "lmstar", "policy_mode": "free", "fallback_slack": -1.0}]},
     ["planners[0].fallback_slack: ", "must be a number >= 0 (inf included), got -1.0"]),
    ({"eps": [0.5]}, ["eps: ", ">= 1"]),
    ({"agents": "5..10"}, ["agents: ", "array"]),
    ({"agents": {"start": 5, "end": 10}}, ["agents.end: ", "unknown key"]),
    ({"planners": ["astar"]}, ["planners[0].planner: ", "unknown planner 'astar'"]),
    ({"planners": [{"planner": "mstar", "policy": "learned"}]}, ["planners[0].policy: "]),
    ({"planners": [{"planner": "mstar", "model": "x.onnx"}]}, ["planners[0].model: ", "policy = 'model'"]),
    ({"planners": ["mstar", "mstar"]}, ["planners: ", "distinct"]),
    ({"test_sets": [{"source": "movingai", "scenario": 1}]}, ["test_sets[0].scenario: ", "unknown key"]),
    ({"stop_after_failure": 1}, ["stop_after_failure: ", "true or false"]),
])
def test_bad_configs_name_the_key_and_the_file(overrides, words):
    with pytest.raises(lmstar.InvalidInputError) as e:
        tiny_config(**overrides)
    assert "tiny.toml" in str(e.value)
    for w in words:
        assert w in str(e.value)


def test_bad_config_on_the_command_line(lmstar_cli, write_toml):
    path = write_toml('test_sets = ["movingai"]\nplanners = ["mstar"]\neps = [1.0]\nagents = [5]\nworkers = "two"\n')
    line = lmstar_cli("eval", "--config", path).assert_bad_input()
    assert "workers: " in line and str(path) in line
    line = lmstar_cli("eval", "--config", write_toml("eps = [1.0\n", "broken.toml")).assert_bad_input()
    assert "broken.toml" in line and "not valid TOML" in line
    line = lmstar_cli("eval", "--config", path.parent / "missing.toml").assert_bad_input()
    assert "missing.toml" in line


def test_lm_star_rows_fail_up_front_with_one_clear_error(lmstar_cli, write_toml, tmp_path):
    path = write_toml('test_sets = [{ source = "movingai", maps = ["room-32-32-4"], scenarios = 1 }]\n'
                      'planners = ["mstar", { planner = "mstar", policy = "model", model = "missing.onnx" }]\n'
                      'eps = [1.0]\nagents = [5]\n')
    run = lmstar_cli("eval", "--config", path, "--out", tmp_path / "out")
    line = run.assert_bad_input()
    assert "planners[1]" in line and "cannot run" in line and "missing.onnx" in line
    assert not (tmp_path / "out" / "results.jsonl").exists()


def test_a_generated_folder_is_a_test_set(lmstar_cli, tmp_path):
    assert lmstar_cli("gen", "-o", tmp_path / "set", "--maps", 2, "--agents", 4, "--seed", 3).code == 0
    c = tiny_config(test_sets=[{"name": "gen", "source": str(tmp_path / "set")}], planners=["mstar"])
    scenarios = resolve_test_set(c.test_sets[0])
    assert len(scenarios) == 2 and all(s.size == 4 for s in scenarios)
    assert all(Path(s.map_path).name == Path(s.scen).stem + ".map" for s in scenarios)
    with pytest.raises(lmstar.InvalidInputError, match="N = 5 but scenario .* has 4 agents"):
        sweep_instances(c)  # agents 1..5, 4 entries: refused, not left out
    instances = sweep_instances(tiny_config(test_sets=[{"name": "gen", "source": str(tmp_path / "set")}],
                                            planners=["mstar"], agents={"start": 1, "stop": 4}))
    assert sorted({i.agents for i in instances}) == [1, 2, 3, 4]
    assert len(instances) == 8


def test_a_missing_test_set_folder(tmp_path):
    c = tiny_config(test_sets=[{"name": "seen", "source": str(tmp_path / "nope")}])
    with pytest.raises(lmstar.InvalidInputError, match="test set 'seen': no folder"):
        sweep_instances(c)
    with pytest.raises(lmstar.InvalidInputError, match="no map"):
        sweep_instances(tiny_config(test_sets=[{"source": "movingai", "maps": ["room-64"]}]))


def test_policy_rows_avoid_and_lm_star_rules():
    c = tiny_config(planners=[{"planner": "odrmstar", "policy": "avoid"},
                              {"planner": "odrmstar", "policy": "model", "policy_mode": "tie-break", "gate_radius": 0},
                              {"planner": "odrmstar", "policy": "model"}])
    avoid, tie, lm = c.planners
    assert (avoid.label, avoid.solve_kwargs()) == ("odrmstar+avoid", {"planner": "odrmstar", "policy": "avoid"})
    assert tie.label == "lm-odrmstar[policy=tie-break][gate=0]"
    assert tie.solve_kwargs() == {"planner": "odrmstar", "policy": "model",
                                  "options": PolicyOptions(policy_mode="tie-break", gate_radius=0)}
    # Rows that differ only by their rules have different resume keys.
    keys = {i.key() for i in sweep_instances(c)}
    assert len(keys) == len(sweep_instances(c))
    with pytest.raises(lmstar.InvalidInputError, match="gate_radius applies to policy 'model' or a callable"):
        tiny_config(planners=[{"planner": "odrmstar", "policy": "avoid", "gate_radius": 2}])
    with pytest.raises(lmstar.InvalidInputError, match="tie-break"):
        tiny_config(planners=[{"planner": "odrmstar", "policy": "model", "policy_mode": "loose"}])
    bounded = tiny_config(planners=[{"planner": "odrmstar", "policy": "model", "policy_mode": "bounded"}]).planners[0]
    assert bounded.label == "lm-odrmstar[policy=bounded]"
    assert bounded.solve_kwargs() == {"planner": "odrmstar", "policy": "model",
                                      "options": PolicyOptions(policy_mode="bounded")}
    capped = tiny_config(planners=[{"planner": "odrmstar", "policy": "model", "policy_mode": "bounded",
                                    "fallback_slack": 20.0}]).planners[0]
    assert capped.label == "lm-odrmstar[policy=bounded][slack=20.0]"
    assert capped.solve_kwargs() == {"planner": "odrmstar", "policy": "model",
                                     "options": PolicyOptions(policy_mode="bounded", fallback_slack=20.0)}


def test_avoid_horizon_rows():
    c = tiny_config(planners=[{"planner": "odrmstar", "policy": "avoid", "avoid_horizon": 1},
                              {"planner": "odrmstar", "policy": "model", "avoid_horizon": 3}])
    one, lm = c.planners
    assert (one.label, one.solve_kwargs()) == ("odrmstar+avoid[horizon=1]",
                                               {"planner": "odrmstar", "policy": "avoid",
                                                "options": PolicyOptions(avoid_horizon=1)})
    assert lm.label == "lm-odrmstar[horizon=3]"
    with pytest.raises(lmstar.InvalidInputError, match="avoid_horizon applies to policy 'avoid' or 'model'"):
        tiny_config(planners=[{"planner": "odrmstar", "avoid_horizon": 2}])
    for bad in (0, 33):
        with pytest.raises(lmstar.InvalidInputError, match="avoid_horizon"):
            tiny_config(planners=[{"planner": "odrmstar", "policy": "avoid", "avoid_horizon": bad}])


def test_race_rows():
    c = tiny_config(planners=[{"planner": "odrmstar", "policy": "avoid", "race": 4},
                              {"planner": "odrmstar", "policy": "model", "race": 1},
                              {"planner": "odrmstar", "policy": "paths", "race": 1}])
    avoid, lm, paths = c.planners
    assert (avoid.label, avoid.solve_kwargs()) == ("odrmstar+avoid[race=4]",
                                                   {"planner": "odrmstar", "policy": "avoid",
                                                    "options": PolicyOptions(race=4)})
    assert lm.label == "lm-odrmstar[race=1]"
    assert (paths.label, paths.solve_kwargs()) == ("odrmstar+paths[race=1]",
                                                   {"planner": "odrmstar", "policy": "paths",
                                                    "options": PolicyOptions(race=1)})
    with pytest.raises(lmstar.InvalidInputError, match="race applies to policy 'avoid' or 'paths' .*, not 'optimal'"):
        tiny_config(planners=[{"planner": "odrmstar", "race": 2}])
    with pytest.raises(lmstar.InvalidInputError, match="race"):
        tiny_config(planners=[{"planner": "odrmstar", "policy": "avoid", "race": -1}])
    # race = 0 turns the race off (the model races by default): it is passed on as such.
    (off,) = tiny_config(planners=[{"planner": "odrmstar", "policy": "model", "race": 0}]).planners
    assert off.label == "lm-odrmstar[race=0]" and off.solve_kwargs()["options"].race == 0
    (dflt,) = tiny_config(planners=[{"planner": "odrmstar", "policy": "model", "race_parallel": True}]).planners
    assert dflt.solve_kwargs() == {"planner": "odrmstar", "policy": "model",
                                   "options": PolicyOptions(race_parallel=True)}
    with pytest.raises(lmstar.InvalidInputError, match="race_parallel needs a race"):
        tiny_config(planners=[{"planner": "odrmstar", "policy": "model", "race": 0, "race_parallel": True}])
    (par,) = tiny_config(planners=[{"planner": "odrmstar", "policy": "model", "race": 1,
                                    "race_parallel": True}]).planners
    assert par.label == "lm-odrmstar[race=1][parallel=True]"
    assert par.solve_kwargs() == {"planner": "odrmstar", "policy": "model",
                                  "options": PolicyOptions(race=1, race_parallel=True)}
    with pytest.raises(lmstar.InvalidInputError, match="race_parallel needs a race"):
        tiny_config(planners=[{"planner": "odrmstar", "policy": "avoid", "race_parallel": True}])
    with pytest.raises(lmstar.InvalidInputError, match="race_parallel"):
        tiny_config(planners=[{"planner": "odrmstar", "policy": "avoid", "race": 1, "race_parallel": 1}])


def test_base_policy_rows():
    (lm,) = tiny_config(planners=[{"planner": "mstar", "policy": "model", "base_policy": "paths",
                                   "policy_mode": "bounded"}]).planners
    assert lm.label == "lmstar[policy=bounded][others=paths]"
    assert lm.solve_kwargs() == {"planner": "mstar", "policy": "model",
                                 "options": PolicyOptions(base_policy="paths", policy_mode="bounded")}
    with pytest.raises(lmstar.InvalidInputError, match="base_policy applies to policy 'model' or a callable"):
        tiny_config(planners=[{"planner": "odrmstar", "policy": "paths", "base_policy": "avoid"}])
    with pytest.raises(lmstar.InvalidInputError, match="base_policy"):
        tiny_config(planners=[{"planner": "lmstar", "base_policy": "model"}])
    with pytest.raises(lmstar.InvalidInputError, match="avoid_horizon applies where the base policy is 'avoid'"):
        tiny_config(planners=[{"planner": "lmstar", "base_policy": "paths", "avoid_horizon": 3}])
    (lm,) = tiny_config(planners=[{"planner": "mstar", "policy": "model", "base_policy": "avoid",
                                   "avoid_horizon": 3}]).planners
    assert lm.label == "lmstar[others=avoid][horizon=3]"


def test_a_removed_option_is_no_config_key():
    """``avoid_follows`` and ``base_prior`` were experiments (docs/experiments/follows,
    docs/experiments/avoid-expert): a config key for them is unknown now (stored rows that carry
    them as fields still read: the next test)."""
    for key, value in (("avoid_follows", "phi"), ("base_prior", 3.0)):
        with pytest.raises(lmstar.InvalidInputError, match="unknown key"):
            tiny_config(planners=[{"planner": "odrmstar", "policy": "model", key: value}])


def test_stored_rows_with_a_removed_option_read(tmp_path):
    import json

    from lmstar.eval.results import read_rows

    row = {"test_set": "t", "map": "m.map", "scen": "m.scen", "agents": 5, "planner": "odrmstar",
           "policy": "model", "model": None, "label": "lm-odrmstar[follows=phi]", "eps": 1.1, "status": "solved",
           "avoid_follows": "phi", "base_prior": 3.0}
    (tmp_path / "results.jsonl").write_text(json.dumps(row) + "\n", encoding="utf-8")
    (got,) = read_rows(tmp_path / "results.jsonl")
    assert (got["avoid_follows"], got["base_prior"]) == ("phi", 3.0)


def test_fallback_slack_rows():
    c = tiny_config(planners=[{"planner": "mstar", "policy": "model", "policy_mode": "free", "fallback_slack": 1.0}])
    (lm,) = c.planners
    assert lm.label == "lmstar[policy=free][slack=1.0]"
    assert lm.solve_kwargs()["options"].fallback_slack == 1.0
    with pytest.raises(lmstar.InvalidInputError, match="fallback_slack applies to policy 'model' or a callable"):
        tiny_config(planners=[{"planner": "odrmstar", "fallback_slack": 1.0}])
    with pytest.raises(lmstar.InvalidInputError, match="fallback_slack"):
        tiny_config(planners=[{"planner": "odrmstar", "policy": "model", "fallback_slack": -1.0}])


@pytest.mark.parametrize("path", sorted((ROOT / "configs" / "eval").glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_sweep_config_loads_and_resolves(path, monkeypatch):
    """Each config under configs/eval parses, names a distinct label per planner row, and
    resolves its test sets to instances (the commands in docs/results.md run them as they are),
    except folders under data/ and runs/, which a user writes first (docs/data.md; a config
    whose test set is under runs/ says in its header how to write it)."""
    monkeypatch.chdir(ROOT)  # test-set folders are taken from the working directory
    c = load_config(path)
    labels = [p.label for p in c.planners]
    assert labels and len(set(labels)) == len(labels), labels
    assert c.name == path.stem
    for t in c.test_sets:
        if t.source != "movingai" and Path(t.source).parts[0] in ("data", "runs"):
            continue
        assert resolve_test_set(t), (path.name, t.name)


def test_a_movingai_layout_folder_and_a_loose_scenario_are_test_sets(tmp_path):
    import shutil

    import lmstar

    root = tmp_path / "mapf"
    for sub in ("mapf-map", "scen-random", "scen-even"):
        (root / sub).mkdir(parents=True)
    for m in ("random-32-32-20", "random-64-64-10"):
        shutil.copy(lmstar.data_path(m + ".map"), root / "mapf-map")
    shutil.copy(lmstar.data_path("random-32-32-20-random-1.scen"), root / "scen-random")
    shutil.copy(lmstar.data_path("random-32-32-20-random-1.scen"), root / "scen-even" / "random-32-32-20-even-1.scen")
    shutil.copy(lmstar.data_path("random-64-64-10-generated-1.scen"), root / "scen-random")
    c = tiny_config(test_sets=[{"name": "mapf", "source": str(root)}], planners=["mstar"])
    scenarios = resolve_test_set(c.test_sets[0])
    assert sorted((s.map, s.scen) for s in scenarios) == [
        ("random-32-32-20", "scen-even/random-32-32-20-even-1.scen"),
        ("random-32-32-20", "scen-random/random-32-32-20-random-1.scen"),
        ("random-64-64-10", "scen-random/random-64-64-10-generated-1.scen")]
    assert all(Path(s.map_path).parent.name == "mapf-map" for s in scenarios)
    loose = tiny_config(test_sets=[{"name": "one",
                                    "source": str(root / "scen-random" / "random-32-32-20-random-1.scen")}])
    (only,) = resolve_test_set(loose.test_sets[0])
    assert only.map == "random-32-32-20" and Path(only.map_path).parent.name == "mapf-map"
    # The same map name in two places, neither next to the scenario: ambiguous, said so.
    (root / "copy").mkdir()
    shutil.copy(lmstar.data_path("random-32-32-20.map"), root / "copy")
    with pytest.raises(lmstar.InvalidInputError, match="ambiguous"):
        resolve_test_set(c.test_sets[0])


def test_expansion_and_search_memory_limits():
    from lmstar.eval.aggregate import category

    c = tiny_config()
    assert c.expansion_limit is None and c.search_memory_gb is None
    assert c.search_memory_limit_bytes == (1 << 30) * 3 // 4  # 3/4 of the worker cap
    assert tiny_config(memory_limit_gb=0).search_memory_limit_bytes is None  # lmstar.solve's default
    c = tiny_config(expansion_limit=1000, search_memory_gb=0.5)
    assert c.expansion_limit == 1000 and c.search_memory_limit_bytes == 1 << 29
    assert tiny_config(search_memory_gb=0).search_memory_limit_bytes == 0  # none
    # unset, the new keys leave the hash of an existing config as it was
    assert "expansion_limit" not in tiny_config().effective()
    assert tiny_config(expansion_limit=1000).digest() != tiny_config().digest()
    for bad in ({"expansion_limit": 0}, {"search_memory_gb": -1.0}):
        with pytest.raises(lmstar.InvalidInputError, match=next(iter(bad))):
            tiny_config(**bad)
    # their statuses are counted with the other limit rows and with the out-of-memory rows
    assert category("expansion_limit") == "limit" and category("memory_limit") == "memory"


def test_config_arrays_of_numbers_must_be_finite():
    from typing import List

    from lmstar._config import check_value

    assert check_value([1, 2.5], List[float], "k", "f.toml") == [1.0, 2.5]
    for bad in (float("inf"), float("nan")):
        with pytest.raises(lmstar.InvalidInputError, match=r"f\.toml: k: must be an array of finite numbers, got"):
            check_value([1.0, bad], List[float], "k", "f.toml")


@pytest.mark.parametrize("overrides, key", [
    ({"agent": [5]}, "agent"),
    ({"planners": [{"planner": "mstar", "polcy": "avoid"}]}, "planners[0].polcy"),
])
def test_an_unknown_key_lists_the_allowed_keys_once_each_sorted(overrides, key):
    with pytest.raises(lmstar.InvalidInputError) as e:
        tiny_config(**overrides)
    message = str(e.value)
    assert f"{key}: unknown key (allowed: " in message
    allowed = message.split("(allowed: ", 1)[1].rstrip(")").split(", ")
    assert allowed == sorted(set(allowed)), allowed
    assert "agents" in allowed if key == "agent" else "policy" in allowed


def test_shipped_lm_star_rows_that_ran_in_m_star_stay_in_m_star_under_their_labels():
    """``planner = "lmstar"`` is LM*(ODrM*) now; the shipped configs whose rows ran as M* with the
    model say so (``planner = "mstar", policy = "model"``), so that their labels ("lmstar...")
    still name the rows of docs/results."""
    for path in sorted((ROOT / "configs" / "eval").glob("*.toml")):
        text = path.read_text()
        assert 'planner = "lmstar"' not in text, path.name
        for p in load_config(path).planners:
            if p.policy == "model" and p.label.startswith("lmstar"):
                assert p.planner == "mstar", (path.name, p.label)
    (lm,) = tiny_config(planners=["lmstar"]).planners
    assert (lm.planner, lm.policy, lm.label) == ("odrmstar", "model", "lm-odrmstar")


def test_lacam_rows_run_at_eps_1_and_take_no_m_star_options():
    c = tiny_config(planners=["lacam", {"planner": "lacam", "policy": "paths", "anytime": True}], eps=[1.1, 10.0])
    first, anytime = c.planners
    assert (first.label, first.eps, anytime.label, anytime.eps) == ("lacam", (1.0,), "lacam+paths[anytime]", (1.0,))
    assert anytime.solve_kwargs() == {"planner": "lacam", "policy": "paths", "anytime": True}
    model = tiny_config(planners=[{"planner": "lacam", "policy": "model", "policy_mode": "tie-break"}]).planners[0]
    assert model.solve_kwargs()["policy"] == "model"
    for row, key in (({"planner": "lacam", "policy": "paths", "race": 1}, "race"),
                     ({"planner": "lacam", "eps": [1.1]}, "eps")):
        with pytest.raises(lmstar.InvalidInputError, match=rf"planners\[0\]\.{key}"):
            tiny_config(planners=[row])
